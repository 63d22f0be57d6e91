"""Hypothesis strategies over KBs: ``states(kb)``, ``kbdiffs(kb)``, ``kbs()``."""

from __future__ import annotations

import itertools
from typing import Any, Iterable, Mapping

from hypothesis import assume
from hypothesis import strategies as st

from ..checker import Checked
from ..engine import State
from .kbgen import INTS, SYMS, Gen, KBGen
from .kbinfo import GeneratedKB, actions_of, checked_of, declared_domains

#: combinations of argument values above which a predicate's facts are sampled, not enumerated
MAX_COMBOS = 48


def _pick(draw, xs: list):
    return xs[draw(st.integers(0, len(xs) - 1))]


def _coin(draw, pct: float) -> bool:
    """True with probability ``pct``; shrinks towards False."""
    return draw(st.integers(0, 99)) >= 100 - round(100 * pct)


def _facts_of(draw, name: str, types: tuple[str, ...], domains: Mapping[str, list], density: float) -> list[tuple]:
    pools = [domains.get(t) or ["x"] for t in types]
    size = 1
    for p in pools:
        size *= len(p)
    if size <= MAX_COMBOS:
        return [(name, *combo) for combo in itertools.product(*pools) if _coin(draw, density)]
    n = draw(st.integers(0, max(1, round(density * 8))))
    return [(name, *(_pick(draw, p) for p in pools)) for _ in range(n)]


@st.composite
def _states(draw, checked: Checked, domains: dict, density, prev_density: float, did_p: float, only, exclude, fixed, prev_fixed, fields):
    d = draw(st.sampled_from(density)) if isinstance(density, (list, tuple)) else density
    facts = list(fixed)
    for name, sig in sorted(checked.signatures.items()):
        if sig.kind != "raw" or name in exclude or (only is not None and name not in only):
            continue
        facts += _facts_of(draw, name, sig.types, domains, d)
    prev = list(prev_fixed)
    for name, sig in sorted(checked.signatures.items()):
        if sig.kind != "field" or name == "did" or name in exclude or (fields is not None and name not in fields):
            continue
        prev += _facts_of(draw, name, sig.types, domains, prev_density)
    acts = actions_of(checked)
    if acts and "did" not in exclude and _coin(draw, did_p):
        name, types = _pick(draw, acts)
        prev.append(("did", [name, *(_pick(draw, domains.get(t) or ["x"]) for t in types)] if types else name))
    return State.of(facts, prev)


def states(
    kb: Any,
    *,
    domains: Mapping[str, Iterable] | None = None,
    ints: Iterable[int] = (0, 1, 2, 3),
    density: float | tuple[float, ...] = (0.15, 0.3, 0.5),
    prev_density: float = 0.4,
    did: float = 0.6,
    only: Iterable[str] | None = None,
    fields: Iterable[str] | None = None,
    exclude: Iterable[str] = (),
    fixed: Iterable[tuple] = (),
    prev_fixed: Iterable[tuple] = (),
) -> st.SearchStrategy[State]:
    """States of ``kb``: S0 raw facts drawn from its signatures, previous-step L0 fields and a
    previous action (``did``), with argument values from the declared domains.

    ``domains`` overrides the values of a type (``{"recep": ["fridge_1", "sink_1"]}``); ``only``
    restricts the raw facts drawn, ``fields`` the previous-step fields (``fields=()`` draws
    none), ``exclude`` removes predicates; ``fixed``/``prev_fixed`` facts are always present.
    Each possible fact is in the state with probability ``density`` (one of them, drawn) and
    shrinks towards absent, so counterexamples shrink to few facts."""
    checked = checked_of(kb)
    doms = declared_domains(checked, ints=ints)
    if isinstance(kb, GeneratedKB):
        doms.update({k: list(v) for k, v in kb.domains.items()})
    for k, v in (domains or {}).items():
        doms[k] = list(v)
    return _states(checked, doms, density, prev_density, did, set(only) if only is not None else None, set(exclude),
                   tuple(tuple(f) for f in fixed), tuple(tuple(f) for f in prev_fixed), set(fields) if fields is not None else None)


# ------------------------------------------------------------------ random KBs


class _Draws:
    def __init__(self, draw) -> None:
        self.draw = draw


@st.composite
def _kbs(draw, only_valid: bool) -> GeneratedKB:
    g = KBGen(Gen(_Draws(draw)))
    text = g.build()
    out = GeneratedKB(text, tuple(g.raws), tuple(g.actions), tuple(g.preds), {t: tuple(SYMS) for t in g.symtypes} | {"int": tuple(INTS)})
    if only_valid:
        from ..errors import KBTypeError

        try:
            out.checked()
        except KBTypeError:
            assume(False)
    return out


def kbs(*, only_valid: bool = True) -> st.SearchStrategy[GeneratedKB]:
    """Small random KBs (every layer's constructs: fields, recursive and stratified predicates,
    aggregates, operators, tied priorities, monitors, recovery rules, task schemas).

    With ``only_valid`` (the default) every KB passes the checker; without it the few the
    checker rejects are drawn too (its diagnostics are then what is under test)."""
    return _kbs(only_valid)


__all__ = ["GeneratedKB", "checked_of", "declared_domains", "kbs", "states"]
