"""kintsugi.fastsplit: relations split by constant head arguments give the same atoms.

The soundness tests (recorded states of every domain against clingo, random KBs in the
reference-equivalence test) run with the split on; these check the split itself: which
literals read a part, what a part holds, and that the decisions are those of the unsplit
fast path."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kintsugi import ir
from kintsugi.engine import Engine, State
from kintsugi.fastsplit import PREFIX, split_clauses

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data" / "states"


def _states(domain: str) -> tuple[str, list[State]]:
    doc = json.loads((DATA / domain / "states.json").read_text(encoding="utf-8"))
    return str(ROOT / doc["kb"]), [State.of([tuple(f) for f in s["facts"]], [tuple(f) for f in s["prev"]]) for s in doc["states"]]


def test_task_steps_read_their_own_part():
    kb, _ = _states("metaworld")
    eng = Engine.from_file(kb, cache_size=0)
    prog = [c for c in eng.program.clauses if c.logical]
    out = split_clauses(prog, eng.fast.inputs)
    assert out[: len(prog)] != prog  # bodies rewritten
    parts = {c.head.pred for c in out[len(prog):]}
    assert parts and all(p.startswith(PREFIX) for p in parts)
    # every part is defined by copies of the clauses whose head constants match, nothing else
    for c in out[len(prog):]:
        base = c.head.pred.split("_", 2)[2]
        assert any(o.head.pred == base and o.head.args == c.head.args for o in prog)
    # a candidate's step literal k_cur(F, Step, _) reads a part; literals with variables there do not
    for c in out:
        for l in c.body:
            if isinstance(l, ir.AtomLit) and l.atom.pred == "k_cur":
                assert not all(isinstance(a, (ir.Const, ir.Int)) for a in l.atom.args[:2])


def test_no_constant_heads_nothing_split():
    kb, _ = _states("kitchen")
    eng = Engine.from_file(kb, cache_size=0)
    prog = [c for c in eng.program.clauses if c.logical and c.head.pred != "k_sdone" and c.head.pred != "k_cur"]
    # a program whose relations have no constant head positions in common comes back as it is
    plain = [c for c in prog if not c.head.args or all(not isinstance(a, (ir.Const, ir.Int)) for a in c.head.args)]
    assert split_clauses(plain, eng.fast.inputs) == plain


@pytest.mark.parametrize("domain", ["metaworld", "textcraft", "alfworld", "kitchen"])
def test_split_and_unsplit_decide_alike(domain, monkeypatch):
    import kintsugi.fastpath as fp

    kb, states = _states(domain)

    def run() -> list:
        eng = Engine.from_file(kb, cache_size=0)
        got = [(d.to_dict(), d.fields) for d in (eng.decide(s, trace=t) for s in states for t in (False, True))]
        assert eng.stats["fast"] == 2 * len(states)
        return got

    split = run()
    monkeypatch.setattr(fp, "split_clauses", lambda clauses, inputs=frozenset(): list(clauses))
    assert run() == split
