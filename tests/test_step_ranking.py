"""docs/DSL.md, "How step actions and rules rank": one ranking over every candidate,
(priority desc, declaration order of the entry, candidate index), whatever its kind."""

from __future__ import annotations

import pytest

from kintsugi.engine import Engine, parse_asp_state
from kintsugi.syntax import kb_from_text

HEAD = """
type item.
raw want(item).
raw got(item).
raw alarm.
primitive command(str).
skill GET(I: item) = command("get {I}").
skill WAIT = command("wait").
operator get(I: item) pre want(I) skill GET(I).
operator wait skill WAIT.
"""
TASK = """
task fetch(I: item) priority {tp} when want(I)
  step take : do get(I) until got(I)
  step rest : Gated
  done got(I).
"""
RULE = "rule Plain priority {rp} when want(_) do wait.\n"
GATED = "rule Gated priority {gp} when want(_) do wait.\n"
STATE = "want(apple)."


def _decide(text: str, state: str = STATE):
    return Engine(kb_from_text(HEAD + text, "rank.kb")).decide(parse_asp_state(state))


def test_higher_priority_wins_across_kinds():
    d = _decide(GATED.format(gp=1) + RULE.format(rp=40) + TASK.format(tp=60))
    assert d.rule_key == "L7.task.fetch" and d.action == "get(apple)" and d.priority == 60
    d = _decide(GATED.format(gp=1) + RULE.format(rp=70) + TASK.format(tp=60))
    assert d.rule_key == "L4.rule.Plain" and d.priority == 70


@pytest.mark.parametrize("rule_first", [True, False])
def test_equal_priority_goes_to_the_entry_declared_first(rule_first):
    parts = [RULE.format(rp=50), TASK.format(tp=50)]
    text = GATED.format(gp=1) + "".join(parts if rule_first else parts[::-1])
    d = _decide(text)
    assert d.rule_key == ("L4.rule.Plain" if rule_first else "L7.task.fetch")


def test_default_task_priority_is_50():
    d = _decide(GATED.format(gp=1) + RULE.format(rp=49) + TASK.replace(" priority {tp}", ""))
    assert d.rule_key == "L7.task.fetch" and d.priority == 50
    d = _decide(GATED.format(gp=1) + RULE.format(rp=51) + TASK.replace(" priority {tp}", ""))
    assert d.rule_key == "L4.rule.Plain"


def test_a_gated_rule_keeps_its_own_priority_not_the_tasks():
    # once the item is got step `rest` is current; `done alarm` keeps the task active
    kb = GATED.format(gp=5) + RULE.format(rp=20) + TASK.format(tp=90).replace("done got(I).", "done alarm.")
    d = _decide(kb, "want(apple). got(apple).")
    assert d.rule_key == "L4.rule.Plain"  # Gated (5) is current through the task (90) but ranks at 5
    kb = GATED.format(gp=30) + RULE.format(rp=20) + TASK.format(tp=1).replace("done got(I).", "done alarm.")
    d = _decide(kb, "want(apple). got(apple).")
    assert d.rule_key == "L4.rule.Gated" and d.priority == 30


def test_a_gated_rule_does_not_fire_outside_its_step():
    kb = GATED.format(gp=30) + RULE.format(rp=20) + TASK.format(tp=1)
    d = _decide(kb)  # step `take` is current, not `rest`
    assert d.rule_key == "L4.rule.Plain"


def test_a_monitor_outranks_steps_by_default():
    mon = "monitor alarmed when alarm recover do wait.\n"
    d = _decide(GATED.format(gp=1) + TASK.format(tp=999) + mon, "want(apple). alarm.")
    assert d.rule_key == "L5.monitor.alarmed" and d.priority == 1000


def test_rules_win_over_done():
    # every task done, but a rule still fires: the decision is that rule's action, not `done`
    kb = GATED.format(gp=1) + RULE.format(rp=5) + TASK.format(tp=50)
    d = _decide(kb, "want(apple). got(apple).")
    assert d.status == "action" and d.rule_key == "L4.rule.Plain"
    d = _decide(GATED.format(gp=1) + TASK.format(tp=50), "want(apple). got(apple).")
    assert d.status == "done"
