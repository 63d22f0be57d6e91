"""The fast path's relations split by their constant head arguments.

A predicate whose clause heads all carry constants at the same argument positions (the
compiler's task steps, ``k_sdone(F, Step, Args)`` and ``k_cur(F, Step, Args)``, are the
common case) is read by most body literals with constants at those positions too:
``k_cur(pick_family, lift, k_args(T))`` needs only the clauses whose head is
``k_cur(pick_family, lift, _)``. Evaluating the whole relation for such a literal computes
every other step's condition as well. :func:`split_clauses` gives each such literal a part
of its own, ``k_splitN(...)``, defined by exactly the clauses whose head constants equal the
literal's (renamed copies); a clause whose head has other constants there cannot produce a
matching atom, so the part holds exactly the relation's atoms that match the literal. The
whole relation keeps its clauses for every other reader (non-constant literals, aggregate
bodies, the engine's lookups and the prover). Recursive predicates are not split. The
program clingo grounds is not changed; ``k_`` names are reserved for the engine, and
``k_split`` is used by nothing else.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Iterable

from . import ir
from .compiler import CClause

PREFIX = "k_split"
#: predicates never split: the candidates' atoms and the selection the engine reads
KEEP = ("k_fires", "k_best", "k_win")


def _value(t: ir.Term) -> tuple | None:
    if isinstance(t, ir.Const):
        return ("c", t.name)
    if isinstance(t, ir.Int) and not isinstance(t.value, bool):
        return ("i", t.value)
    return None


def _reads(lits: Iterable[ir.Literal]) -> set[str]:
    out: set[str] = set()
    for l in lits:
        if isinstance(l, ir.AtomLit):
            out.add(l.atom.pred)
        elif isinstance(l, ir.Cmp):
            for side in (l.left, l.right):
                if isinstance(side, ir.Aggregate):
                    out |= _reads(side.body)
    return out


def _recursive(clauses: list[CClause]) -> set[str]:
    """Predicates that reach themselves through clause bodies (any polarity, aggregates too)."""
    graph: dict[str, set[str]] = {}
    for c in clauses:
        graph.setdefault(c.head.pred, set()).update(_reads(c.body))
    out = set()
    for p in graph:
        seen: set[str] = set()
        stack = list(graph[p])
        while stack:
            q = stack.pop()
            if q == p:
                out.add(p)
                break
            if q not in seen:
                seen.add(q)
                stack.extend(graph.get(q, ()))
    return out


def split_clauses(clauses: Iterable[CClause], inputs: set[tuple] = frozenset()) -> list[CClause]:  # type: ignore[assignment]
    """``clauses`` (the logical program) with constant-pattern body literals reading parts,
    followed by the parts' clauses. ``inputs``: (pred, arity) keys of state facts (never split)."""
    clauses = list(clauses)
    by_key: dict[tuple, list[CClause]] = {}
    for c in clauses:
        by_key.setdefault((c.head.pred, c.head.arity), []).append(c)
    rec = _recursive(clauses)
    positions: dict[tuple, tuple[int, ...]] = {}
    for key, cls in by_key.items():
        if key[0] in KEEP or key in inputs or key[0] in rec or key[0].startswith(PREFIX):
            continue
        pos = tuple(i for i in range(key[1]) if all(_value(c.head.args[i]) is not None for c in cls))
        if pos and len({tuple(_value(c.head.args[i]) for i in pos) for c in cls}) > 1:
            positions[key] = pos
    if not positions:
        return clauses
    parts: dict[tuple, str] = {}  # (key, constants) -> part name

    def lit(l: ir.Literal) -> ir.Literal:
        if not isinstance(l, ir.AtomLit) or l.prev:
            return l
        key = (l.atom.pred, l.atom.arity)
        pos = positions.get(key)
        if pos is None:
            return l
        vals = tuple(_value(l.atom.args[i]) for i in pos)
        if None in vals:
            return l
        name = parts.get((key, vals))
        if name is None:
            name = parts[(key, vals)] = f"{PREFIX}{len(parts)}_{key[0]}"
        return replace(l, atom=replace(l.atom, pred=name))

    out = [replace(c, body=tuple(lit(l) for l in c.body)) for c in clauses]
    done: set = set()
    while len(done) < len(parts):  # a part's clauses may read further parts
        for (key, vals), name in list(parts.items()):
            if (key, vals) in done:
                continue
            done.add((key, vals))
            pos = positions[key]
            for c in by_key[key]:
                if tuple(_value(c.head.args[i]) for i in pos) == vals:
                    out.append(replace(c, head=replace(c.head, pred=name), body=tuple(lit(l) for l in c.body)))
    return out
