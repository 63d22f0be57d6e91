"""The search editor's vocabulary: candidates, failure sites and the small helpers the
candidate generators share (:mod:`.candidates`, :mod:`.clauses`, :mod:`.ontology`)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from itertools import product

from kintsugi import ir
from kintsugi.engine import Decision

from ..evidence import FailurePoint

GUARD_KINDS = ("field", "ground", "pred", "relation", "affordance", "raw")


@dataclass(frozen=True)
class Candidate:
    rank: int
    kind: str
    diff: dict = field(hash=False, compare=False)
    note: object = ""  # e.g. the literal a guard_add adds

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.diff, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Site:
    point: FailurePoint
    decision: Decision


LAYER_ORDER = {"L1": 0, "L0": 1, "L2": 2, "S0": 3}


def signatures(kb: ir.KB) -> dict[str, tuple[str, ...]]:
    """Predicates a guard may use, derived ones first (L1, L0, L2, then S0 raw facts)."""
    found = []
    for i, e in enumerate(kb.entries):
        if isinstance(e, ir.Raw) or (isinstance(e, ir.Relation) and e.kind in GUARD_KINDS):
            found.append((LAYER_ORDER.get(e.layer, 4), i, e.name, tuple(e.types)))
    sig: dict[str, tuple[str, ...]] = {}
    for _l, _i, name, types in sorted(found):
        sig.setdefault(name, types)
    return sig


def _compatible(a: str, b: str) -> bool:
    return a == b or "any" in (a, b)


def var_types(lits, sig: dict, extra: dict | None = None) -> dict[str, str]:
    out: dict[str, str] = dict(extra or {})
    for l in lits:
        if isinstance(l, ir.AtomLit) and not l.negated and l.atom.pred in sig:
            for t, a in zip(sig[l.atom.pred], l.atom.args):
                if isinstance(a, ir.Var) and a.name != "_" and a.name not in out:
                    out[a.name] = t
    return out


def _guard_text(lits) -> str:
    return ir.body_dsl(tuple(lits)) if lits else "true"


def _diff(op: str, key: str, path: str, payload, why: str) -> dict:
    return {"op": op, "layer": key.split(".")[0], "key": key, "path": path, "payload": payload, "rationale": f"search editor: {why}"}


def round_robin(lists: list[list]) -> list:
    """Every list's first item (in list order), then every list's second, and so on."""
    out: list = []
    for i in range(max((len(l) for l in lists), default=0)):
        out += [l[i] for l in lists if i < len(l)]
    return out


def _fillings(types: tuple[str, ...], vt: dict[str, str], max_vars: int = 2, allow_free: bool = False):
    """Argument tuples for a predicate: rule variables of a compatible type, or `_`
    (all `_` only with ``allow_free``: "some such atom holds")."""
    options = []
    for t in types:
        opts = [ir.Var(v) for v, vtype in sorted(vt.items()) if _compatible(t, vtype)]
        options.append(opts + [ir.Var("_")])
    for args in product(*options):
        named = [a.name for a in args if a.name != "_"]
        if len(named) != len(set(named)) or len(named) > max_vars:
            continue
        if types and not named and not allow_free:
            continue
        yield tuple(args)


def _rewrite(e: ir.Relation, ci: int, clause: ir.Clause | None) -> str:
    """The DSL of relation ``e`` with its clause ``ci`` replaced by ``clause`` (dropped if None)."""
    clauses = e.clauses[:ci] + ((clause,) if clause is not None else ()) + e.clauses[ci + 1 :]
    return replace(e, clauses=clauses, annotations=()).dsl()
