"""The fast path (kintsugi.fastpath) and the fresh-solve clingo path decide alike.

Recorded states from every domain's rollouts (``tests/data/states/<domain>/states.json``,
each file names the KB and the command that recorded it) are decided by an engine with
the fast path and by one that grounds every state with clingo. Action, rule, skill call,
effects, proof, fired list and the next step's fields must be identical, with and
without proofs, and the fast path must really have been taken (no silent fallback).
Random KBs are covered by the reference-equivalence property test (the engine it runs
takes the fast path).
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from kintsugi.checker import check
from kintsugi.engine import Engine, State
from kintsugi.fastpath import SUP, Text, Unsupported, order_key
from kintsugi.syntax import kb_from_text

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data" / "states"
DOMAINS = ["kitchen", "textcraft", "alfworld", "metaworld"]


def recorded(domain: str) -> tuple[str, list[State]]:
    doc = json.loads((DATA / domain / "states.json").read_text(encoding="utf-8"))
    states = [State.of([tuple(f) for f in s["facts"]], [tuple(f) for f in s["prev"]]) for s in doc["states"]]
    return str(ROOT / doc["kb"]), states


def same(fast: Engine, slow: Engine, state: State, trace: bool, what: str) -> None:
    before = fast.stats["fast"]
    a = fast.decide(state, trace=trace)
    b = slow.decide(state, trace=trace)
    _same(fast, before, a, b, what)


def _same(fast: Engine, before: int, a, b, what: str) -> None:
    assert fast.stats["fast"] == before + 1, f"{what}: the fast path fell back to clingo"
    assert a.to_dict() == b.to_dict(), f"{what}: decisions differ\nfast:  {a.to_dict()}\nclingo: {b.to_dict()}"
    assert a.fields == b.fields and a.action_fact == b.action_fact, f"{what}: next-step fields differ"


@pytest.mark.parametrize("domain", DOMAINS)
def test_recorded_states(domain):
    kb, states = recorded(domain)
    assert len(states) >= 40, f"{domain}: too few recorded states"
    fast = Engine.from_file(kb, cache_size=0)
    slow = Engine.from_file(kb, cache_size=0, fast=False)
    assert fast.fast is not None, f"{domain}: the KB is outside the fast path"
    statuses = Counter()
    for i, s in enumerate(states):
        same(fast, slow, s, trace=i % 3 == 0, what=f"{domain} state {i}")
        statuses[fast.decide(s, trace=False).status] += 1
    assert statuses["action"] > 0
    assert slow.stats["fast"] == 0 and slow.stats["solves"] > 0


def test_why_not_uses_clingo():
    kb, states = recorded("kitchen")
    eng = Engine.from_file(kb, cache_size=0)
    d = eng.decide(states[0], why_not=True)
    assert eng.stats["fast"] == 0 and eng.stats["solves"] == 1
    assert d == Engine.from_file(kb, cache_size=0, fast=False).decide(states[0], why_not=True)


def test_value_order_is_clingos():
    import clingo

    vals = [SUP, Text("b"), Text("a"), ("f", 1, 2), ("g", 1), ("f", 2), "b", "a", 3, -1, ("", 1), "zz"]
    syms = [clingo.Supremum, clingo.String("b"), clingo.String("a"), clingo.Function("f", [clingo.Number(1), clingo.Number(2)]),
            clingo.Function("g", [clingo.Number(1)]), clingo.Function("f", [clingo.Number(2)]), clingo.Function("b"), clingo.Function("a"),
            clingo.Number(3), clingo.Number(-1), clingo.Function("", [clingo.Number(1)]), clingo.Function("zz")]
    assert [str(syms[i]) for i in sorted(range(len(vals)), key=lambda i: order_key(vals[i]))] == [str(s) for s in sorted(syms)]


def test_outside_the_fast_path_falls_back():
    text = """
type t.
raw big(int).
primitive cmd(str).
skill go(N: int) = cmd("go {N}").
rule R priority 1 when big(N), M = N * 4 do go(M).
"""
    checked = check(kb_from_text(text))
    eng = Engine(checked, cache_size=0)
    s = State.of([("big", 2**30)])
    with pytest.raises(Unsupported):
        eng.fast.model(s).lookup("k_win", 3)
    d = eng.decide(s, trace=False)  # clingo decides it (and wraps the integer)
    assert eng.stats["fast"] == 0 and eng.stats["solves"] == 1
    assert d == Engine(checked, cache_size=0, fast=False).decide(s, trace=False)


@pytest.mark.parametrize("domain", ["textcraft", "metaworld"])
def test_fast_path_modes_decide_alike(domain, monkeypatch):
    """Semi-naive rounds vs naive iteration of recursive components, and the memo paused
    (and resumed) vs always on, give the same decisions on the recorded states."""
    import kintsugi.fastpath as fp

    kb, states = recorded(domain)

    def run() -> tuple[list, Engine]:
        eng = Engine.from_file(kb, cache_size=0)
        return [(d.to_dict(), d.fields) for d in (eng.decide(s, trace=False) for s in states)], eng

    base, eng = run()
    assert eng.stats["fast"] == len(states)
    if domain == "textcraft":  # its demand closure is recursive: the delta rounds really ran
        assert any(c.variants for cls in eng.fast.clauses.values() for c in cls if c.variants is not fp._LATER)
    monkeypatch.setattr(fp, "SEMI_NAIVE", False)
    assert run()[0] == base
    monkeypatch.setattr(fp, "SEMI_NAIVE", True)
    monkeypatch.setattr(fp, "MEMO_PROBE", 1)
    monkeypatch.setattr(fp, "MEMO_RATE", 10**9)
    monkeypatch.setattr(fp, "MEMO_PAUSE", 3)  # every node: one memo lookup, then three without
    paused, eng = run()
    assert paused == base
    assert any(st[2] for st in eng.fast.memo_stats.values())
