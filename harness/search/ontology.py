"""L2 ontology candidates: a constant the world shows but the ontology does not know.

From the failure evidence alone (the faulty KB and the facts of the failure states): a
constant that occurs in the failure states' facts, at an argument whose declared type is
one the L2 relations use (e.g. ``etype``), and that no L2 fact mentions, is given the L2
facts of an existing constant of the same type (``add_object_fact``: the donor's facts of
one relation, with the donor replaced by the new constant). One candidate per (new
constant, donor, relation).

Donors are constants of that type the L2 facts mention but the failure states do not (a
known constant that is there needs no stand-in). They are ranked by the role they share with
the new constant: the known constants the states show in the most similar places (the
(predicate, argument) places a constant and the constants beside it in a fact take) give
the (relation, argument) places of their L2 facts, and a donor with more of those places
comes first (a receptacle type stands in for a receptacle type); then by how many distinct
shown constants the donor's L2 facts name (facts about the things in this world); then by
name. Relations come in the KB's order, those the failing decisions
reach through the dependency graph first. Ranked low (:data:`RANK`) and capped
(:data:`MAX_CANDIDATES`, :data:`MAX_DONORS` per new constant).
"""

from __future__ import annotations

from kintsugi import ir

from .vocab import Candidate, _diff, signatures

RANK = 4
MAX_CANDIDATES = 12
MAX_DONORS = 4
MAX_NEW = 3


def _l2_relations(kb: ir.KB) -> list[ir.Relation]:
    return [e for e in kb.entries if isinstance(e, ir.Relation) and e.layer == "L2" and e.kind in ("relation", "affordance") and e.clauses]


def _fact_consts(c: ir.Clause) -> list[str] | None:
    """The constant names of a ground fact's arguments (None for a rule or a non-constant head)."""
    if c.body or not all(isinstance(a, (ir.Const, ir.Int, ir.Str)) for a in c.head.args):
        return None
    return [a.name if isinstance(a, ir.Const) else None for a in c.head.args]


def mirror_candidates(kb: ir.KB, sites, reached_keys: set[str] | None = None) -> list:
    """``add_object_fact`` candidates (see the module docstring); ``sites`` are the editor's failure sites."""

    rels = _l2_relations(kb)
    if not rels or not sites:
        return []
    l2_types = {t for r in rels for t in r.types}
    known: dict[str, set[str]] = {}  # type -> constants the L2 facts mention at arguments of that type
    mentioned: set[str] = set()
    for r in rels:
        for c in r.clauses:
            names = _fact_consts(c)
            for t, n in zip(r.types, names or ()):
                if n is not None:
                    known.setdefault(t, set()).add(n)
                    mentioned.add(n)
    sig = signatures(kb)
    shown: set[str] = set()  # every constant of the failure states
    new: dict[str, str] = {}  # constant -> its declared type, in the order the states show them
    around: dict[str, set[str]] = {}  # constant -> the constants it shares a fact with
    ctx: dict[str, set[tuple[str, int]]] = {}  # constant -> the (predicate, argument) places it takes
    for s in sites:
        for f in s.point.facts:
            if not f:
                continue
            types = sig.get(f[0], ())
            args = [a for a in f[1:] if isinstance(a, str)]
            for i, (t, a) in enumerate(zip(types, f[1:])):
                if not isinstance(a, str):
                    continue
                shown.add(a)
                ctx.setdefault(a, set()).add((f[0], i))
                around.setdefault(a, set()).update(b for b in args if b != a)
                if t in l2_types and a not in mentioned and a not in new and ir.LNAME_RE.match(a):
                    new[a] = t
    if not new:
        return []

    def places(c: str) -> set[tuple[str, int]]:
        """Where a constant occurs in the states, and where the constants beside it occur."""
        out = set(ctx.get(c, ()))
        for b in around.get(c, ()):
            out |= {("~" + p, i) for p, i in ctx.get(b, ())}
        return out

    roles_of: dict[str, set[tuple[str, int]]] = {}  # known constant -> the (relation, argument) places of its L2 facts
    for r in rels:
        for c in r.clauses:
            for i, n in enumerate(_fact_consts(c) or ()):
                if n is not None:
                    roles_of.setdefault(n, set()).add((r.key, i))
    reached_keys = reached_keys or set()
    order = sorted(range(len(rels)), key=lambda i: (rels[i].key not in reached_keys, i))
    out: list = []
    for const, t in list(new.items())[:MAX_NEW]:
        # the known constants the states show in the most similar places stand for its role
        mine = places(const)
        alike = sorted(((-len(mine & places(k)), k) for k in shown if k in mentioned and known.get(t) and k in known[t]), key=lambda x: x)
        best = alike[0][0] if alike else 0
        roles = set().union(*(roles_of.get(k, set()) for score, k in alike if score == best and score < 0)) if alike else set()
        donors = []
        for d in sorted(known.get(t, ()) - shown):
            near: set[str] = set()  # the shown constants the donor's L2 facts name
            for r in rels:
                for c in r.clauses:
                    names = _fact_consts(c) or []
                    if d in names:
                        near.update(n for n in names if n is not None and n != d and n in shown)
            donors.append((-len(roles & roles_of.get(d, set())), -len(near), d))
        for *_score, d in sorted(donors)[:MAX_DONORS]:
            for i in order:
                r = rels[i]
                facts = []
                for c in r.clauses:
                    names = _fact_consts(c)
                    if names is None or d not in names:
                        continue
                    args = tuple(ir.Const(const) if isinstance(a, ir.Const) and a.name == d else a for a in c.head.args)
                    facts.append(ir.Atom(r.name, args).dsl() + ".")
                if facts:
                    out.append(Candidate(RANK, "l2_mirror", _diff("add_object_fact", r.key, "", " ".join(facts), f"{const} (shown, not in the ontology) gets the {r.name} facts of {d}"), note=(const, d)))
    return out[:MAX_CANDIDATES]
