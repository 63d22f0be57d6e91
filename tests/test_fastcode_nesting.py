"""Generated clause code stays within CPython's 20 statically nested blocks.

A schema step's k_cur clause tests every earlier step done and a rule's body loops once per
positive atom; a 25-step schema and a 25-atom body must decide on the fast path, exactly as
the fresh clingo solve does (atoms with every argument bound are membership tests, not
loops; a clause still deeper keeps the interpreted plan)."""

from __future__ import annotations

import pytest

from kintsugi import ir
from kintsugi.engine import Engine, State
from kintsugi.fastcode import MAX_NESTING, NoCode, compile_clause
from kintsugi.fastpath import HELPERS
from kintsugi.syntax import kb_from_text

N = 25


def _kb() -> str:
    lines = [
        "type task_id.", "type stage.", "raw task_name(task_id).", "raw reached(stage).", "raw v(int, int).",
        "primitive go(str).", 'skill GO(S: stage) = go("{S}").',
    ]
    lines += [f"object s{i} : stage." for i in range(N)]
    lines.append("operator advance(S: stage) pre not reached(S) skill GO(S).")
    lines.append("task long(T: task_id) priority 50 when task_name(T)")
    lines += [f"  step p{i} : do advance(s{i}) until reached(s{i})" for i in range(N)]
    lines.append(f"  done reached(s{N - 1}).")
    body = ", ".join(f"v({i}, X{i})" for i in range(N))
    lines.append(f"pred wide(int) {{ wide(X0 + X{N - 1}) :- {body}. }}")
    lines.append(f"rule Wide priority 60 when wide(S), S > 100 do advance(s{N - 2}).")
    return "\n".join(lines)


def _states() -> list[State]:
    out = []
    for done in (0, 1, 12, 19, 20, 21, 23, 24, 25):
        for scale in (1, 100):  # wide(X0 + X24): 24 (Wide does not fire) or 2400 (it does)
            facts = [("task_name", "t1")] + [("reached", f"s{i}") for i in range(done)] + [("v", i, scale * i) for i in range(N)]
            out.append(State.of(facts))
    return out


@pytest.mark.parametrize("trace", [False, True])
def test_long_schema_and_wide_body_decide_as_the_fresh_solve(trace):
    fast, fresh = (Engine(kb_from_text(_kb(), "long.kb"), fast=f, cache_size=0) for f in (True, False))
    states = _states()
    got = [fast.decide(s, trace=trace) for s in states]
    want = [fresh.decide(s, trace=trace) for s in states]
    assert fast.stats["fast"] == len(states) and fresh.stats["fast"] == 0
    assert [(d.to_dict(), d.fields) for d in got] == [(d.to_dict(), d.fields) for d in want]
    actions = [d.action for d in got]
    assert actions[0] == "advance(s0)" and actions[1] == f"advance(s{N - 2})"  # the schema; Wide outranks it
    assert actions[10] == "advance(s21)" and got[-1].status == "done"  # 21 steps done; all 25


def test_a_body_deeper_than_the_limit_raises_nocode():
    # 25 loops over p(I, X) with unbound I: the generated code would nest 26 blocks
    body = [ir.AtomLit(ir.Atom("p", (ir.Var(f"I{i}"), ir.Var(f"X{i}")))) for i in range(N)]
    with pytest.raises(NoCode, match="nested blocks"):
        compile_clause(ir.Atom("q", (ir.Var("X0"),)), body, HELPERS)
    fn = compile_clause(ir.Atom("q", (ir.Var("X0"),)), body[: MAX_NESTING - 2], HELPERS)
    assert "for " in fn.source
