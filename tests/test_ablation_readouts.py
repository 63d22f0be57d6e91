"""`kintsugi ablate --readouts`: query, plan, effect and stress readouts per KB variant
(kintsugi.readouts), on the kitchen's smoke bank (seeds 0-5, dev split)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kintsugi.ablation import ablate
from kintsugi.engine import Engine
from kintsugi.readouts import collect, effect_readout, plan_readout, query_readout, readouts, stress_readout
from kintsugi.registry import get_domain
from kintsugi.syntax import kb_from_modules, load_modules

ROOT = Path(__file__).resolve().parents[1]
KB = ROOT / "kb" / "examples" / "kitchen.kb"


@pytest.fixture(scope="module")
def setup():
    domain = get_domain("kitchen")
    kb = kb_from_modules(load_modules(str(KB)))
    full = Engine(kb)
    return domain, kb, full, collect(domain, domain.specs("smoke"), full)


def test_full_kb_passes_every_readout(setup):
    domain, _kb, full, col = setup
    row = readouts(full, domain, col)
    for name in ("query", "plan", "effect", "stress"):
        r = getattr(row, name)
        assert r is not None and r.total > 0 and r.passed == r.total, (name, r)
    assert row.plan.total == 6  # one first state per episode


def test_query_expectations_come_from_the_world(setup):
    _domain, _kb, _full, col = setup
    preds = {t.pred for t in col.truths}
    assert {"at", "held", "hands_free", "goal", "is_open"} <= preds
    assert any(t.truth for t in col.truths) and any(not t.truth for t in col.truths)


def test_each_layer_shows_in_its_readout(setup):
    domain, kb, _full, col = setup
    no_l3 = Engine(ablate(kb, "L3"))
    assert effect_readout(no_l3, col).passed == 0  # no effects, no expectation
    assert plan_readout(no_l3, col).passed == 6
    no_l7 = Engine(ablate(kb, "L7"))
    assert plan_readout(no_l7, col).passed == 0  # no task schema covers a goal
    no_l0 = Engine(ablate(kb, "L0"))
    q = query_readout(no_l0, col)
    assert q.passed < q.total  # beliefs (at, held, is_open) are L0 fields
    assert stress_readout(Engine(ablate(kb, "L4")), domain, col).passed == 0


def test_a_wrong_effect_fails_the_effect_probe(setup):
    from kintsugi.syntax import kb_from_text, format_kb

    _domain, kb, _full, col = setup
    text = format_kb(kb)
    assert "eff is_open(R)" in text
    text = text.replace("eff is_open(R)", "eff is_open(R), not at(R)")  # opening does not move the agent
    wrong = Engine(kb_from_text(text, "wrong.kb"))
    r = effect_readout(wrong, col)
    opens = sum(1 for t in col.transitions if t.operator == "open")
    assert opens > 0 and r.passed == r.total - opens


def test_cli_prints_every_column(tmp_path, capsys):
    from kintsugi.cli import main

    out = tmp_path / "rows.json"
    code = main(["ablate", "--domain", "kitchen", "--bank", "smoke", "--layer", "L3", "--readouts", "--workers", "1", "--no-progress", "--json", str(out)])
    assert code == 0
    head = capsys.readouterr().out.splitlines()[0].split()
    assert head[-5:] == ["query", "plan", "effect", "stress", "eff.fail"]
    rows = json.loads(out.read_text())
    assert [r["variant"] for r in rows] == ["full KB", "-L3"]
    assert rows[1]["effect"]["passed"] == 0 and rows[0]["effect"]["passed"] == rows[0]["effect"]["total"] > 0
