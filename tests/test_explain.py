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
