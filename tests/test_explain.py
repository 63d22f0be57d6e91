"""Explanations a KB author can trust: why-not in source order with values, drill-down, compare."""

import json
from pathlib import Path

import pytest

from kintsugi.cli import main
from kintsugi.engine import Engine, State

ROOT = Path(__file__).resolve().parents[1]
THERMO = ROOT / "tests" / "data" / "thermostat.kb"


@pytest.fixture(scope="module")
def thermo():
    return Engine.from_file(THERMO)


def _wn(d, name):
    return next(w for w in d.why_not if w.name == name)


def test_why_not_names_the_guard_literal_first_with_every_failure(thermo):
    # warm room, heater on: StartHeating fails on its guard (too_cold) *and* on heat_on's
    # precondition (not heater_on); the guard is the one the author must read first
    d = thermo.decide(State.of([("temp", 25), ("setpoint", 21), ("heater_is_on",)]), why_not=True)
    assert d.rule == "StopHeating"
    w = _wn(d, "StartHeating")
    assert w.literal == "too_cold" and w.literal_key == "L1.pred.too_cold"
    assert w.reason.startswith("guard:")
    assert [(f.where, f.literal) for f in w.failures] == [("guard", "too_cold"), ("precondition of operator heat_on", "not heater_on")]
    assert w.failures[1].text == "heater_on holds" and w.failures[1].key == "L1.pred.heater_on"


def test_why_not_shows_values_and_threshold_names(thermo):
    d = thermo.decide(State.of([("temp", 25), ("setpoint", 21)], [("stall", 4), ("last_temp", 25)]), why_not=True)
    w = _wn(d, "no_change")  # monitors are named, not numbered
    assert w.key == "L5.monitor.no_change"
    f = w.failures[0]
    assert f.literal == "N >= patience"
    assert f.text == "stall(5): 5 >= patience (6) fails"
    text = d.render()
    assert "monitor #" not in text
    assert "also fired" not in text  # Idle won: nothing lower fired
    text = thermo.decide(State.of([("temp", 25), ("setpoint", 21), ("heater_is_on",)]), why_not=True).render()
    assert "also fired (lower priority, not chosen):\n  refresh  by L4.rule.Idle (priority 1)" in text


def test_comparison_is_fully_substituted():
    kb = THERMO.read_text().replace("rule Idle priority 1 when true do refresh.", "rule Idle priority 1 when true do refresh.\nrule Near priority 60 when temp(T), setpoint(G), T >= G - margin, T < G do heat_on.")
    from kintsugi.syntax import kb_from_text

    e = Engine(kb_from_text(kb, "t.kb"))
    d = e.decide(State.of([("temp", 25), ("setpoint", 21)]), why_not=True)
    f = _wn(d, "Near").failures
    assert [x.literal for x in f] == ["T < G"]
    assert f[0].text == "temp(25), setpoint(21): 25 < 21 fails"
    d = e.decide(State.of([("temp", 17), ("setpoint", 21)]), why_not=True)
    f = _wn(d, "Near").failures
    assert f[0].text == "temp(17), setpoint(21): 17 >= (21 - 2 = 19) fails"


def test_why_not_json_keeps_the_old_keys(thermo):
    d = thermo.decide(State.of([("temp", 25), ("setpoint", 21), ("heater_is_on",)]), why_not=True)
    w = _wn(d, "StartHeating").to_dict()
    assert {"key", "name", "priority", "blocked_by", "blocked_by_key", "reason"} <= set(w)
    assert w["blocked_by"] == "too_cold"
    assert w["failures"][0] == {"where": "guard", "literal": "too_cold", "key": "L1.pred.too_cold", "text": "does not hold", "kind": "absent"}
    json.dumps(d.to_dict())


def test_kitchen_task_gate_and_binding_context():
    e = Engine.from_file(ROOT / "kb" / "examples" / "kitchen.kb")
    from kintsugi.engine import load_state

    d = e.decide(load_state(ROOT / "kb" / "examples" / "states" / "heat_here.json"), why_not=True)
    w = _wn(d, "DepositAtGoal")
    texts = [(f.where, f.literal, f.text) for f in w.failures]
    assert texts[0] == ("guard", "ready(O)", "no matching atom")
    assert ("task step", "step deliver of task heat_task", "step deliver is not current (current: process)") in texts
    # the same failing literal (at(D) in the guard and in put's precondition) is reported once
    assert sum(1 for f in w.failures if f.literal == "at(D)") == 1


# ------------------------------------------------------------------ drill-down and compare

from kintsugi.drilldown import compare, explain_atom, first_difference  # noqa: E402
from kintsugi.engine import load_state  # noqa: E402
from kintsugi.errors import StateError  # noqa: E402

KITCHEN = ROOT / "kb" / "examples" / "kitchen.kb"
START = ROOT / "kb" / "examples" / "states" / "start.json"


def test_explain_a_missing_atom_drills_down():
    e = Engine.from_file(KITCHEN)
    w = explain_atom(e, load_state(START), "ready(O)")
    assert not w.holds and w.key == "L1.pred.ready"
    assert [c.text.split(":")[0] for c in w.children] == ["clause 1 (line 136)", "clause 2 (line 137)"]
    first = w.children[0].children[0]
    assert first.text == "holding_target(O): no matching atom" and first.key == "L1.pred.holding_target"
    deeper = first.children[0]  # why holding_target has no atom, one level down
    assert deeper.text.startswith("holding_target(O) does not hold") and deeper.children
    # depth 1 stops at the blocking literals
    shallow = explain_atom(e, load_state(START), "ready(O)", depth=1)
    assert all(not lit.children for c in shallow.children for lit in c.children)


def test_explain_an_atom_that_holds_gives_its_proof(thermo):
    w = explain_atom(thermo, State.of([("temp", 25), ("setpoint", 21), ("heater_is_on",)]), "heater_on")
    assert w.holds and w.children[0].proof is not None
    assert w.children[0].proof.children[0].text == "heater_is_on"
    w = explain_atom(thermo, State.of([("temp", 17), ("setpoint", 21)]), "too_cold")
    assert w.holds


def test_explain_binds_the_head_and_reports_values(thermo):
    w = explain_atom(thermo, State.of([("temp", 25), ("setpoint", 21)]), "too_cold")
    lit = w.children[0].children[0]
    assert lit.text == "T < G - margin: temp(25), setpoint(21): 25 < (21 - 2 = 19) fails"
    e = Engine.from_file(KITCHEN)
    w = explain_atom(e, load_state(START), "goal(place, T, D)", depth=2)
    assert "no atom matches task_line(place, T, D)" in w.render()


def test_explain_rejects_unknown_predicates_with_a_suggestion(thermo):
    with pytest.raises(StateError, match=r"too_colt is not a predicate of this KB \(did you mean: too_cold\?\)"):
        explain_atom(thermo, State.of([("temp", 1)]), "too_colt")
    with pytest.raises(StateError, match="takes 1 argument"):
        explain_atom(thermo, State.of([("temp", 1)]), "temp(1, 2)")


def test_compare_two_kbs(thermo):
    eager = Engine.from_file(ROOT / "tests" / "data" / "thermostat_eager.kb")
    c = compare(thermo, eager, State.of([("temp", 17), ("setpoint", 21)]))
    assert c.same_action and c.a.rule == "StartHeating" and c.b.rule == "Preheat"
    path, x, y = c.first_difference
    assert path == () and x.key == "L4.rule.StartHeating" and y.key == "L4.rule.Preheat"
    d = c.to_dict()
    assert d["same_action"] and not d["same_rule"]
    same = compare(thermo, thermo, State.of([("temp", 17), ("setpoint", 21)]))
    assert same.first_difference is None and "proofs: identical" in same.render("a", "b")


def test_first_difference_is_the_first_in_preorder():
    from kintsugi.proof import ProofNode as N

    a = N("r", "k", "action", (N("p", "k1", "derived", (N("f(1)", "s", "fact"),)), N("q", "k2", "derived")))
    b = N("r", "k", "action", (N("p", "k1", "derived", (N("f(2)", "s", "fact"),)), N("z", "k2", "derived")))
    path, x, y = first_difference(a, b)
    assert path == ("r", "p") and x.text == "f(1)" and y.text == "f(2)"


def test_solve_cli_explain_and_compare(capsys):
    state = ROOT / "kb" / "examples" / "states" / "start.json"
    assert main(["solve", str(KITCHEN), "--state", str(state), "--explain", "ready(O)", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data[0]["holds"] is False and data[0]["children"]
    assert main(["solve", str(THERMO), "--state", str(state), "--compare", str(KITCHEN)]) == 3  # the state is the kitchen's


def test_shared_bindings_are_said_once():
    e = Engine.from_file(ROOT / "kb" / "alfworld" / "alfworld.kb")
    d = e.decide(load_state(ROOT / "kb" / "alfworld" / "states" / "open_goal_recep.json"), why_not=True)
    f = _wn(d, "DepositHeld").failures[0]
    assert f.literal == "can_put(O, R)" and f.key == "L0.ground.can_put"
    assert f.text.startswith("given holding(creditcard_1), ready(creditcard_1); deliver_to(drawer_1): no atom can_put(creditcard_1, drawer_1); ")
    assert f.text.endswith("; and 4 more")


def test_solve_json_has_the_next_state_fields(capsys):
    state = ROOT / "kb" / "examples" / "states" / "start.json"
    assert main(["solve", str(KITCHEN), "--state", str(state), "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert ["did", ["go", "cabinet_2"]] in out["fields"] or any(f[0] == "did" for f in out["fields"])
    assert "why_not" in out and "trace" in out  # the decision's own keys are unchanged


def test_explanations_are_byte_identical_whatever_the_hash_seed():
    import os
    import subprocess
    import sys

    outs = set()
    for seed in ("0", "7"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        run = lambda *a: subprocess.run([sys.executable, "-m", "kintsugi.cli", "solve", *a], env=env, capture_output=True, text=True, cwd=ROOT).stdout  # noqa: E731
        outs.add(run(str(KITCHEN), "--state", str(START), "--why-not") + run(str(KITCHEN), "--state", str(START), "--explain", "ready(O)"))
    assert len(outs) == 1 and "why not" in outs.pop()


def test_aggregates_and_assignments_show_their_values():
    from kintsugi.syntax import kb_from_text

    base = 'raw item(int).\nprimitive p(str).\nskill S = p("x").\noperator go skill S.\nthreshold most = 2 in [0, 9].\nrule Any priority 1 do go.\n'
    state = State.of([("item", 1), ("item", 2), ("item", 3)])
    e = Engine(kb_from_text(base + "rule Few priority 5 when N = count { X : item(X) }, N <= most do go.\n", "a.kb"))
    assert _wn(e.decide(state, why_not=True), "Few").failures[0].text == "3 <= most (2) fails"
    e = Engine(kb_from_text(base + "rule Few priority 5 when count { X : item(X) } <= most do go.\n", "b.kb"))
    assert _wn(e.decide(state, why_not=True), "Few").failures[0].text == "count{X : item(X)} (= 3) <= most (2) fails"
