"""Recursive components of the fast path, evaluated semi-naively.

A recursive component (predicates that depend on each other, e.g. a demand closure
through a recipe tree) is a monotone fixpoint: the fast path refuses negation and
aggregates inside one (:class:`kintsugi.fastplan.Unsupported`). Naive iteration
re-evaluates every clause on the whole relations each round. Semi-naive evaluation runs,
after a first full round, only the *delta variants* of the clauses: one per positive
body atom of the component, that atom reading only the tuples new in the last round
(``ev.rel((DELTA, pred, arity))``), the other atoms the whole relations. Every binding over
the final relations has a last-arriving tuple and is found in the round after it
arrived, so the atoms are exactly the naive fixpoint's, and the same rule instances are
evaluated (an undefined or out-of-range arithmetic instance fails the same way).
A clause the generator cannot write as a delta variant is evaluated whole every round
(naive for that clause: the same atoms).
"""

from __future__ import annotations

from typing import Any

from . import ir
from .fastcode import DELTA, NoCode, compile_clause
from .fastplan import EMPTY, Rel

# the clauses and the evaluation passed in are kintsugi.fastpath's (_Clause, Evaluation);
# they are not imported here, not even for type checking: fastpath imports this module
_NAIVE = None  # a clause evaluated whole every round


def delta_variants(c: Any, comp: frozenset, helpers: dict[str, Any]) -> list | None:
    """The clause's delta variants in component ``comp`` ([] when its body reads no member:
    it contributes in the first round only), or None when one cannot be written."""
    order = c.plan.order
    at = [j for j, l in enumerate(order) if isinstance(l, ir.AtomLit) and not l.negated and not l.prev and (l.atom.pred, l.atom.arity) in comp]
    out = []
    for j in at:
        # the delta atom first (it is the smallest relation); moving a positive atom
        # earlier keeps the order safe: every later literal still has its variables bound
        body = [order[j], *order[:j], *order[j + 1 :]]
        try:
            out.append(compile_clause(c._atom, body, helpers, delta_at=0))
        except NoCode:
            return _NAIVE
    return out


def fixpoint(ev: Any, members: list, clauses: list, store: dict, variants: list) -> None:
    """Fill ``store[m]`` (fresh, empty relations) for every member: the component's least
    fixpoint. ``variants[i]`` is ``delta_variants`` of ``clauses[i]``."""
    rels = ev.rels
    delta_keys = [(DELTA, *m) for m in members]
    new: dict[tuple, set] = {m: set() for m in members}
    for c in clauses:  # first round: every clause on the (empty) component
        got = store[c.key].tuples
        for t in c.heads(ev):
            if t not in got:
                new[c.key].add(t)
    try:
        while True:
            grew = False
            for m, dk in zip(members, delta_keys):
                d = new[m]
                if d:
                    grew = True
                    rel = store[m]
                    rel.tuples |= d
                    rel.grew()
                rels[dk] = Rel(d) if d else EMPTY
            if not grew:
                return
            new = {m: set() for m in members}
            for c, vs in zip(clauses, variants):
                got = store[c.key].tuples
                bucket = new[c.key]
                if vs is _NAIVE:
                    rows = c.heads(ev)
                    bucket.update(t for t in rows if t not in got)
                    continue
                for v in vs:
                    for t in v(ev):
                        if t not in got:
                            bucket.add(t)
    finally:
        for dk in delta_keys:
            rels.pop(dk, None)

