"""Proofs of candidates whose skill arguments are arithmetic over several variables.

The prover seeds a clause's variables from the proven atom's head arguments. An argument
such as ``k_args(EX + S * 2 - PX)`` cannot be solved for one variable; it must bind nothing
(the body's join binds the variables, then the whole head is checked) rather than reject the
clause, which made every such decision fail with "no support found for k_fires(...)"."""

from __future__ import annotations

import pytest

from kintsugi.engine import Engine, State
from kintsugi.syntax import kb_from_text

TINY = """
type part.
object hook : part.
object hole : part.
raw spot(part, int, int).
raw shift(int).
primitive move_to(int, int).
target pt(part, int, int) {
  pt(P, X + S, Y * 2) :- spot(P, X, Y), shift(S).
}
skill MOVE(X: int, Y: int) = move_to(X, Y).
operator reach
  pre pt(hook, EX, EY), pt(hole, PX, PY), shift(S)
  skill MOVE(EX + S * 2 - PX, EY - PY + (EX - PX) / 2).
rule Reach priority 10 when pt(hook, _, _) do reach.
"""


@pytest.mark.parametrize("fast", [True, False])
def test_proof_of_arithmetic_skill_args_over_one_target_used_twice(fast):
    eng = Engine(kb_from_text(TINY, "tiny.kb"), fast=fast, cache_size=0)
    state = State.of([("spot", "hook", 10, 3), ("spot", "hole", 4, 1), ("shift", 5)])
    quick = eng.decide(state, trace=False)
    d = eng.decide(state, trace=True)
    assert d.status == "action" and d.action == "reach" and d.trace is not None
    # pt(hook) = (15, 6), pt(hole) = (9, 2): (15 + 10 - 9, 6 - 2 + 3)
    assert [c.args for c in d.calls] == [(16, 7)] == [c.args for c in quick.calls]
    shown = {n.text for n in d.trace.walk()}
    assert {"pt(hook,15,6)", "pt(hole,9,2)", "spot(hook,10,3)", "spot(hole,4,1)"} <= shown


def test_fast_and_fresh_solve_proofs_agree():
    state = State.of([("spot", "hook", 10, 3), ("spot", "hole", 4, 1), ("shift", 5)])
    fast, fresh = (Engine(kb_from_text(TINY, "tiny.kb"), fast=f, cache_size=0) for f in (True, False))
    a, b = fast.decide(state, trace=True), fresh.decide(state, trace=True)
    assert fast.stats["fast"] == 1 and fresh.stats["fast"] == 0
    assert a.trace == b.trace and a.to_dict() == b.to_dict()


def test_drill_down_does_not_reject_a_clause_whose_head_arithmetic_it_cannot_solve():
    from kintsugi.drilldown import explain_atom

    eng = Engine(kb_from_text(TINY, "tiny.kb"), cache_size=0)
    state = State.of([("spot", "hook", 10, 3), ("spot", "hole", 4, 1), ("shift", 5)])

    def texts(why):
        yield why.text
        for k in why.children:
            yield from texts(k)

    # pt(hook, 99, 6): the head pt(P, X + S, Y * 2) can give 99 (X + S has two unbound
    # variables, so it binds nothing), and Y * 2 = 6 binds Y = 3; the clause is explained
    why = explain_atom(eng, state, "pt(hook, 99, 6)")
    shown = list(texts(why))
    assert not why.holds
    assert not any("does not match" in t for t in shown), shown
    assert any("clause 1" in t for t in shown), shown
