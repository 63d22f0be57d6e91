"""L6 provenance: the gate stamps what it accepts, blame shows an entry's history, check verifies stamps."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kintsugi import provenance
from kintsugi.cli import main
from kintsugi.edits import KBDiff, apply, write_kb_atomic
from kintsugi.gate import gate, load_kb
from kintsugi.ledger import Ledger
from kintsugi.verifier import Bank, Verifier

from kb_copies import copy_kitchen_kb

ROOT = Path(__file__).resolve().parents[1]
FIX = dict(
    op="add_rule", layer="L4", key="L4.rule.SearchPrior",
    payload="rule SearchPrior priority 40 when best_prior(N), prior_place(R, N) do go(R).",
    rationale="priors find the target sooner", expected_effect="fewer steps",
)


@pytest.fixture
def kb_copy(tmp_path):
    return copy_kitchen_kb(tmp_path)


@pytest.fixture
def gated(kb_copy, tmp_path):
    """A KB weakened by hand, then repaired through the gate: one rejected and one kept proposal."""
    ledger = Ledger(tmp_path / "l.sqlite")
    verifier = Verifier("kitchen", Bank("kitchen", "smoke"), Bank("kitchen", "smoke"), health="steps", smoke=1)
    weak, _ = apply(load_kb(kb_copy), KBDiff(op="remove_rule", layer="L4", key="L4.rule.SearchPrior"))
    write_kb_atomic(kb_copy, weak)
    bad = gate(kb_copy, KBDiff(op="add_rule", layer="L4", key="L4.rule.SearchPrior", payload="rule SearchPrior priority 40 when nope(R) do go(R)."), verifier, ledger, name="kitchen")
    assert bad.decision == "apply_failed"
    kept = gate(kb_copy, KBDiff(**FIX), verifier, ledger, name="kitchen")
    assert kept.decision == "kept", kept.feedback()
    return kb_copy, ledger, bad.proposal_id, kept.proposal_id


def test_gate_stamps_the_entries_it_adds_with_the_committed_proposal_id(gated):
    kb_path, ledger, _, kept_id = gated
    kb = load_kb(kb_path)
    stamped = {e.key: ids for e in kb.entries if (ids := [pid for _, pid in provenance.ledger_ids(e)])}
    assert stamped == {"L4.rule.SearchPrior": [kept_id]}
    assert f'@prov("ledger:{kept_id}", "add_rule")' in kb_path.read_text()
    # the deployed file is exactly the version the ledger recorded for that proposal
    assert ledger.head("kitchen") == ledger.proposal(kept_id)["cand_sha"]
    assert ledger.version(ledger.head("kitchen"))["text"] == kb_path.read_text()
    assert ledger.integrity_problems() == []


def test_a_later_stamp_replaces_the_earlier_one_and_keeps_other_annotations():
    from kintsugi.syntax import kb_from_text

    kb = kb_from_text('@prov("hand", "written")\n@prov("ledger:3", "add_rule")\nthreshold t = 3 in [1, 9].\n')
    out = provenance.stamp(kb, ["L1.threshold.t"], 7, "modify_threshold")
    anns = [a.args for a in out.entries[0].annotations]
    assert anns == [("hand", "written"), ("ledger:7", "modify_threshold")]
    assert provenance.changed_keys(kb, out) == []  # annotations alone are not an edit


def test_blame_lists_rejected_and_kept_proposals(gated, capsys):
    kb_path, ledger, bad_id, kept_id = gated
    rows = provenance.blame(ledger, "L4.rule.SearchPrior")
    assert [(r["id"], r["decision"], r["change"]) for r in rows] == [(bad_id, "apply_failed", "targeted"), (kept_id, "kept", "added")]
    assert main(["ledger", "blame", "L4.rule.SearchPrior", "--ledger", str(ledger.path)]) == 0
    out = capsys.readouterr().out
    assert f"#{kept_id}" in out and "added" in out and "priors find the target sooner" in out
    assert main(["ledger", "blame", "L4.rule.SearchPrior", "--ledger", str(ledger.path), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)[-1]["id"] == kept_id
    assert provenance.blame(ledger, "L4.rule.NoSuchRule") == []


def test_check_with_ledger_accepts_real_stamps_and_names_unknown_ones(gated, tmp_path, capsys):
    kb_path, ledger, bad_id, kept_id = gated
    assert main(["check", str(kb_path), "--ledger", str(ledger.path)]) == 0
    text = kb_path.read_text()
    kb_path.write_text(text.replace(f"ledger:{kept_id}", "ledger:999"))
    capsys.readouterr()
    assert main(["check", str(kb_path), "--ledger", str(ledger.path)]) == 2
    err = capsys.readouterr().err
    assert "ledger proposal 999" in err and "L4.rule.SearchPrior" in err and ":" in err.splitlines()[0]
    kb_path.write_text(text.replace(f"ledger:{kept_id}", f"ledger:{bad_id}"))
    assert main(["check", str(kb_path), "--ledger", str(ledger.path)]) == 2
    assert "was not accepted (apply_failed)" in capsys.readouterr().err
    assert main(["check", str(kb_path), "--ledger", str(tmp_path / "missing.sqlite")]) == 5
