"""What the strategies need to know about a KB: its checked form, its types' domains, its actions."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from .. import ir
from ..checker import Checked, check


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


def actions_of(checked: Checked) -> list[tuple[str, tuple[str, ...]]]:
    acts = [(op.name, tuple(p.type for p in op.params)) for op in checked.operators.values()]
    names = {a for a, _ in acts}
    acts += [(s.name, tuple(p.type for p in s.params)) for s in checked.skills.values() if s.name[0].islower() and s.name not in names]
    return sorted(acts)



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
