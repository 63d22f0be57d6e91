"""`kintsugi solve` on a saved ALFWorld state gives the OpenGoalRecep proof a reader can follow."""

from pathlib import Path

from kintsugi.cli import main
from kintsugi.engine import Engine, load_state, trace_within_kb

ROOT = Path(__file__).resolve().parents[1]
KB = ROOT / "kb/alfworld/alfworld.kb"
STATE = ROOT / "kb/alfworld/states/open_goal_recep.json"


def test_open_goal_recep_proof():
    engine = Engine.from_file(KB)
    d = engine.decide(load_state(STATE), why_not=True)
    assert d.rule == "OpenGoalRecep" and d.action == "open(drawer_1)"
    assert d.calls[0].args == ("open drawer_1",)
    assert trace_within_kb(d, engine.kb) == []
    texts = [n.text for n in d.trace.walk()]
    # the proof names what the agent holds, where it must go, where it is, and that the put is not yet admissible
    assert "holding(creditcard_1)" in texts and "here(drawer_1)" in texts
    assert "not can_put(creditcard_1,drawer_1)" in texts
    assert "adm_open(drawer_1)" in texts  # under text+admissible, can_open rests on the admissible command
    assert [w.name for w in d.why_not][:3] == ["no_effect", "UseLamp", "DepositHeld"]


def test_solve_cli_prints_the_tree(capsys):
    assert main(["solve", str(KB), "--state", str(STATE), "--why-not"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("action: open(drawer_1)\nrule:   L4.rule.OpenGoalRecep")
    assert "├── holding(creditcard_1)  [L0.field.holding]" in out
