"""Clause edits of derived relations (L0 fields and grounds, L1 predicates).

The failing decisions depend on derived relations whose clauses may state an assumption
the world no longer keeps (a fact believed for the rest of the episode from one
observation, an item marked unusable by one refusal). The edits here rewrite one clause of
such a relation (``modify_predicate``, the payload the whole entry's DSL):

- a clause that carries a field over (``f(X) :- prev f(X)``) dropped: the fact no longer
  persists by itself;
- a body literal dropped (only when the clause stays safe: every variable of the head, of a
  negated literal and of a comparison still bound by a positive atom);
- a literal added: a positive, then a negated, atom of a KB predicate whose arguments are
  the clause's variables of a compatible type or ``_`` (at least one variable shared). The
  predicates are those of the clause's layer or below (S0, L2 and L0 for an L0 clause; L1
  too for an L1 clause), never one that depends on the relation edited (no cycle), ``did``
  or a ``k_`` ablation predicate.

Relations come in the order of :func:`order_relations`; within a relation, literal
additions (of each clause positive first, over the clause's own layer first), then literal
drops, then carry-over clauses dropped (one rank later). The edits of a field that blocks
every rule by holding (:func:`blocking_beliefs`) rank 0 and share the kind
``clause_belief``; every other clause edit ranks last and shares the kind ``clause`` (a
rejection by the gate demotes a whole group, so their many relations do not crowd the
rounds). A cap bounds what one relation and all of them contribute, so generating and
screening them stays cheap: literal additions to L1 clauses were once removed from the
editor because their thousands of candidates crowded the screen.
"""

from __future__ import annotations

import re
from dataclasses import replace

from kintsugi import ir

from .vocab import Candidate, _diff, _fillings, _rewrite, round_robin, var_types

#: edits of one relation, and of all relations together
PER_RELATION = 16
MAX_CLAUSE_EDITS = 96
#: literal additions per clause
PER_CLAUSE_ADDS = 8
#: the rank of the clause edits of relations the evidence does not single out
LATE = 5
EDITABLE = ("field", "ground", "pred")
BELOW = {"L0": ("L0", "L2", "S0"), "L1": ("L1", "L0", "L2", "S0")}
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _depends_on(kb: ir.KB) -> dict[str, set[str]]:
    """Relation name -> every name its clauses (transitively) read."""
    direct: dict[str, set[str]] = {}
    for e in kb.entries:
        if isinstance(e, ir.Relation):
            names = direct.setdefault(e.name, set())
            for c in e.clauses:
                for l in c.body:
                    names.update(_IDENT.findall(l.dsl()))
    closed: dict[str, set[str]] = {}
    for name in direct:
        seen, todo = set(), [name]
        while todo:
            n = todo.pop()
            for m in direct.get(n, ()):
                if m not in seen:
                    seen.add(m)
                    todo.append(m)
        closed[name] = seen
    return closed


def _layers(kb: ir.KB) -> dict[str, str]:
    out: dict[str, str] = {}
    for e in kb.entries:
        if isinstance(e, (ir.Raw, ir.Relation)):
            out.setdefault(e.name, e.layer)
    return out


def _safe(head: ir.Atom, body: tuple) -> bool:
    """Every variable of the head, a negated literal or a comparison occurs in a positive atom."""
    bound = {v for l in body if isinstance(l, ir.AtomLit) and not l.negated for v in ir.term_vars_many(l.atom.args)}
    need = set(ir.term_vars_many(head.args))
    for l in body:
        if isinstance(l, ir.AtomLit) and l.negated:
            need |= set(ir.term_vars_many(l.atom.args))
        elif isinstance(l, ir.Cmp):
            need |= set(ir.term_vars_many((l.left, l.right)))
    need.discard("_")
    return need <= bound


def _carry_over(e: ir.Relation, c: ir.Clause) -> bool:
    return any(isinstance(l, ir.AtomLit) and l.prev and not l.negated and l.atom.pred == e.name for l in c.body)


def relation_edits(kb: ir.KB, e: ir.Relation, sig: dict, rank: int, deps: dict | None = None, layers: dict | None = None) -> list[Candidate]:
    """The clause edits of one relation, uncapped: literal additions (round-robin over the
    clauses), then literal drops (rank ``rank``), then carry-over clauses dropped (``rank`` + 1:
    forgetting a belief altogether is the larger change; a condition added to when it is
    believed, the smaller)."""
    deps = _depends_on(kb) if deps is None else deps
    layers = _layers(kb) if layers is None else layers
    drops: list[Candidate] = []
    carry: list[Candidate] = []
    adds: list[list[Candidate]] = []
    allowed = BELOW.get(e.layer, ())
    for ci, c in enumerate(e.clauses):
        if _carry_over(e, c) and len(e.clauses) > 1:
            carry.append(Candidate(rank + 1, f"clause_drop:{e.name}", _diff("modify_predicate", e.key, "clauses", _rewrite(e, ci, None), f"drop the carry-over clause {c.dsl()} of {e.name}")))
        for i, l in enumerate(c.body):
            if isinstance(l, ir.AtomLit) and l.prev and l.atom.pred == e.name:
                continue  # the carry-over literal itself: the clause dropped above
            body = c.body[:i] + c.body[i + 1 :]
            if not body or not _safe(c.head, body):
                continue
            drops.append(Candidate(rank, f"clause_drop:{e.name}", _diff("modify_predicate", e.key, "clauses", _rewrite(e, ci, replace(c, body=body)), f"drop {l.dsl()} from clause {ci + 1} of {e.name}"), note=l))
        if _carry_over(e, c):
            continue  # a carried-over fact keeps the condition it was first derived under
        vt = var_types(c.body, sig, {a.name: t for a, t in zip(c.head.args, e.types) if isinstance(a, ir.Var) and a.name != "_"})
        present = {l.atom for l in c.body if isinstance(l, ir.AtomLit)}
        preds = [
            (p, t) for p, t in sig.items()
            if p != e.name and p != "did" and not p.startswith("k_") and layers.get(p) in allowed and e.name not in deps.get(p, ())
        ]
        preds.sort(key=lambda pt: allowed.index(layers[pt[0]]))  # the clause's own layer first (stable)
        pos: list[Candidate] = []
        neg: list[Candidate] = []
        for p, types in preds:
            for args in _fillings(types, vt, max_vars=2):
                atom = ir.Atom(p, args)
                if atom in present:
                    continue
                for negated, bucket in ((False, pos), (True, neg)):
                    lit = ir.AtomLit(atom, negated=negated)
                    body = c.body + (lit,)
                    if not _safe(c.head, body):
                        continue
                    bucket.append(Candidate(rank, f"clause_add:{e.name}", _diff("modify_predicate", e.key, "clauses", _rewrite(e, ci, replace(c, body=body)), f"add {lit.dsl()} to clause {ci + 1} of {e.name}"), note=lit))
        adds.append((pos + neg)[:PER_CLAUSE_ADDS])
    return round_robin(adds) + drops + carry


def _negated_names(entries) -> set[str]:
    """Predicates the entries read under ``not`` (a fact of theirs blocks a derivation by holding)."""
    out: set[str] = set()
    for e in entries:
        for body in [c.body for c in getattr(e, "clauses", ())] + [tuple(getattr(e, a, ()) or ()) for a in ("guard", "trigger", "pre")]:
            out.update(l.atom.pred for l in body if isinstance(l, ir.AtomLit) and l.negated and not l.prev)
    return out


def order_relations(relations: list) -> list:
    """The editable relations of ``relations`` (nearest first), the belief state first: L0
    relations before L1 predicates (an assumption about the world lives in what the KB
    believes, and the L1 comparisons have their own inversions), and within a layer those that
    ``relations`` read under ``not`` in the same step (whose facts block a derivation by
    holding) first."""
    neg = _negated_names(relations)
    editable = [e for e in relations if isinstance(e, ir.Relation) and e.kind in EDITABLE]
    return sorted(dict.fromkeys(editable), key=lambda e: (e.layer != "L0", e.name not in neg))


def blocking_beliefs(relations: list, sites: list) -> set[str]:
    """L0 fields that block a failing decision by holding: read under ``not`` (same step) by
    ``relations`` and holding at a failure point where no rule fires (the fields the decision
    there persists)."""
    neg = _negated_names(relations)
    fields = {e.name for e in relations if isinstance(e, ir.Relation) and e.kind == "field"}
    held = {f[0] for s in sites if s.point.reason != "progress" and s.decision.status == "none" for f in s.decision.fields}
    return neg & fields & held


def clause_edits(kb: ir.KB, relations: list, sig: dict, sites: list) -> list[Candidate]:
    """Clause edits of ``relations`` (what the failing decisions depend on, nearest first; see
    :func:`order_relations`): at most PER_RELATION each, relation after relation, at most
    MAX_CLAUSE_EDITS in all. Those of a :func:`blocking_beliefs` field rank 0 (first: the
    evidence names the belief that stops every rule) and share the kind ``clause_belief``; the
    others rank LATE (after every other edit) and share the kind ``clause``. One rejection by
    the gate demotes a whole group, so they do not take the rounds of the other edits (with a
    kind per blocking relation, kitchen's `at`, `is_open` and `visited` took 9 of the 18
    proposals of `delete_rule-016`, a deleted `OpenHere`, and its repair was lost)."""
    deps, layers = _depends_on(kb), _layers(kb)
    blocking = blocking_beliefs(relations, sites)
    ordered = order_relations(relations)
    ordered = [e for e in ordered if e.name in blocking] + [e for e in ordered if e.name not in blocking]
    out: list[Candidate] = []
    for e in ordered:
        edits = relation_edits(kb, e, sig, 0 if e.name in blocking else LATE, deps, layers)[:PER_RELATION]
        # one kind for each group, so that one rejection by the gate demotes the whole group
        edits = [replace(c, kind="clause_belief" if e.name in blocking else "clause") for c in edits]
        out += edits
        if len(out) >= MAX_CLAUSE_EDITS:
            break
    return out[:MAX_CLAUSE_EDITS]
