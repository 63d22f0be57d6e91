"""`kintsugi repair`: a mutated kitchen KB repaired by the search editor within a small budget."""

import json
from dataclasses import replace
from pathlib import Path


from kintsugi.cli import main
from kintsugi.gate import load_kb
from kintsugi.ledger import Ledger
from kintsugi.syntax import format_kb
from kintsugi.verifier import Bank, Verifier

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT / "kb/examples/kitchen.kb"
FOCUS, PROTECT, HELDOUT = "seed:0-29", "seed:30-41", "seed:1000-1029"
BUDGET = 700


def drop_literal(tmp_path: Path) -> Path:
    """Fault: TransportToGoal loses its `ready(O)` literal (it then carries objects that are not ready)."""
    kb = load_kb(KITCHEN)
    ents = []
    for e in kb.entries:
        if e.key == "L4.rule.TransportToGoal":
            e = replace(e, guard=tuple(l for l in e.guard if "ready" not in l.dsl()))
        ents.append(e)
    path = tmp_path / "faulty.kb"
    path.write_text(format_kb(kb.replace_entries(tuple(ents))), encoding="utf-8")
    return path


def solved(kb, bank: str) -> int:
    v = Verifier("kitchen", Bank("kitchen", bank), Bank("kitchen", bank), allow_heldout=True)  # measuring, not tuning
    return v._evaluate(kb, v.focus)[0].solved


def test_repair_restores_a_mutated_kitchen_kb(tmp_path, capsys):
    faulty = drop_literal(tmp_path)
    before_text = faulty.read_text()
    good = load_kb(KITCHEN)
    target = solved(good, FOCUS)
    assert solved(load_kb(faulty), FOCUS) < target  # the fault matters on the focus bank
    out = tmp_path / "repaired.kb"
    code = main([
        "repair", str(faulty), "--domain", "kitchen", "--focus", FOCUS, "--protect", PROTECT, "--budget-episodes", str(BUDGET),
        "--rounds", "12", "--smoke", "1", "--workers", "1", "--run-dir", str(tmp_path / "run"), "-o", str(out),
    ])
    report = json.loads(capsys.readouterr().out)
    assert code == 0
    assert faulty.read_text() == before_text  # the input is never overwritten
    repaired = load_kb(out)
    assert report["final_focus"] == [target, 30]
    assert report["budget"]["eval_episodes"] <= BUDGET + 40  # the last proposal may overrun by one evaluation
    assert 1 <= report["budget"]["accepted"] <= 10
    # the repaired KB holds on a bank the editor never saw
    assert solved(repaired, HELDOUT) >= solved(good, HELDOUT)
    # every rolled-out candidate is in the ledger with the gate's decision
    props = Ledger(tmp_path / "run/ledger.sqlite").proposals()
    assert len(props) == report["budget"]["attempted"]
    assert {p["decision"] for p in props} <= {"kept", "verifier_rejected", "apply_failed"}
    assert all(p["diff"]["rationale"].startswith("search editor:") for p in props)


def test_repair_rejects_a_bad_budget(tmp_path, capsys):
    code = main(["repair", str(KITCHEN), "--domain", "kitchen", "--focus", FOCUS, "--protect", PROTECT, "--budget-episodes", "0", "--run-dir", str(tmp_path / "r")])
    assert code != 0
    assert "budget-episodes" in capsys.readouterr().err
