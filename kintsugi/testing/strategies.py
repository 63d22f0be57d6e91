"""Hypothesis strategies over KBs: ``states(kb)``, ``kbdiffs(kb)``, ``kbs()``."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from hypothesis import assume
from hypothesis import strategies as st

from .. import ir
from ..checker import Checked, check
from ..edits import KBDiff
from ..engine import State
from .kbgen import INTS, SYMS, Gen, KBGen

#: combinations of argument values above which a predicate's facts are sampled, not enumerated
MAX_COMBOS = 48


# ------------------------------------------------------------------ resolving a KB


def checked_of(kb: Any) -> Checked:
    """A :class:`Checked` KB from a path, an ``ir.KB``, a ``Checked``, an ``Engine`` or a :class:`GeneratedKB`."""
    from ..engine import Engine
    from ..syntax import kb_from_modules, load_modules

    if isinstance(kb, Checked):
        return kb
    if isinstance(kb, Engine):
        return kb.checked
    if isinstance(kb, GeneratedKB):
        return kb.checked()
    if isinstance(kb, ir.KB):
        return check(kb)
    if isinstance(kb, (str, Path)):
        return check(kb_from_modules(load_modules(kb)))
    raise TypeError(f"expected a KB path, ir.KB, Checked or Engine, got {type(kb).__name__}")


def _subtypes(checked: Checked, t: str) -> set[str]:
    out = {t}
    changed = True
    while changed:
        changed = False
        for name, parent in checked.types.items():
            if parent in out and name not in out:
                out.add(name)
                changed = True
    return out


def declared_domains(kb: Any, *, ints: Iterable[int] = (0, 1, 2, 3)) -> dict[str, list]:
    """Values for each type: declared ``object``s of the type (and its subtypes), constants written
    at positions of that type in L2 relation/affordance facts, or ``<type>_1, <type>_2``."""
    checked = checked_of(kb)
    consts: dict[str, set] = {}
    for e in checked.kb.entries:
        if isinstance(e, ir.Relation):
            for c in e.clauses:
                if c.body:
                    continue
                for a, t in zip(c.head.args, e.types):
                    if isinstance(a, ir.Const):
                        consts.setdefault(t, set()).add(a.name)
    out: dict[str, list] = {"int": list(ints), "str": ["s"]}
    for t in checked.types:
        if t in ir.BUILTIN_TYPES:
            continue
        subs = _subtypes(checked, t)
        vals = {o for o, ot in checked.objects.items() if ot in subs}
        for s in subs:
            vals |= consts.get(s, set())
        out[t] = sorted(vals) or [f"{t}_1", f"{t}_2"]
    out["any"] = sorted({v for t in checked.types if t not in ir.BUILTIN_TYPES for v in out[t]})[:6] or ["x"]
    return out


def _actions(checked: Checked) -> list[tuple[str, tuple[str, ...]]]:
    acts = [(op.name, tuple(p.type for p in op.params)) for op in checked.operators.values()]
    names = {a for a, _ in acts}
    acts += [(s.name, tuple(p.type for p in s.params)) for s in checked.skills.values() if s.name[0].islower() and s.name not in names]
    return sorted(acts)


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
    acts = _actions(checked)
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


@dataclass(frozen=True)
class GeneratedKB:
    """A random KB: its DSL text and the signatures it was generated with."""

    text: str
    raws: tuple[tuple[str, tuple[str, ...]], ...]
    actions: tuple[tuple[str, tuple[str, ...]], ...]
    preds: tuple[tuple[str, tuple[str, ...]], ...]
    domains: Mapping[str, tuple] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.text.strip():
            raise ValueError("a generated KB has text")

    def kb(self) -> ir.KB:
        """Parsed (a parse error here is a bug in the generator)."""
        from ..syntax import kb_from_text

        return kb_from_text(self.text, "<generated>")

    def checked(self) -> Checked:
        """Checked; raises :class:`~kintsugi.errors.KBTypeError` for the few KBs the checker rejects."""
        return check(self.kb())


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


# ------------------------------------------------------------------ KBDiffs

from .diffs import kbdiffs  # noqa: E402  (kbdiffs needs checked_of and declared_domains above)

__all__ = ["GeneratedKB", "checked_of", "declared_domains", "kbdiffs", "kbs", "states"]
