"""The KB type checker: ``TypeCheck(e, layer)`` for every entry, all errors in one run.

``check(kb)`` returns a :class:`Checked` (symbol tables the compiler and the executor
use) or raises :class:`KBTypeError` holding every diagnostic. Warnings (e.g. an
unreachable rule) are kept on the result and printed by ``kintsugi check``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import ir
from .check_strata import StrataMixin
from .check_tables import BUILTIN_DERIVED, BUILTIN_DERIVED_KEY, BUILTIN_FIELDS, TEMPLATE_RE, Signature, TablesMixin
from .check_types import TypesMixin
from .errors import Diagnostic, KBTypeError, SourceCache, Span

__all__ = [
    "BUILTIN_DERIVED", "BUILTIN_DERIVED_KEY", "BUILTIN_FIELDS", "TEMPLATE_RE",
    "Checked", "Checker", "Signature", "check",
]

@dataclass
class Checked:
    """A KB that passed the checker, with its symbol tables."""

    kb: ir.KB
    signatures: dict[str, Signature]
    thresholds: dict[str, int]
    types: dict[str, str | None]
    objects: dict[str, str]
    skills: dict[str, ir.Skill]
    operators: dict[str, ir.Operator]
    primitives: dict[str, ir.Primitive]
    rules: dict[str, ir.Rule]
    recoveries: dict[str, ir.Recovery]
    monitors: dict[str, ir.Monitor]
    tasks: dict[str, ir.Task]
    #: rule name -> tasks/steps that gate it
    gated: dict[str, list[tuple[str, str]]]
    warnings: list[Diagnostic] = field(default_factory=list)

    @property
    def fields(self) -> list[str]:
        return [s.name for s in self.signatures.values() if s.kind in ("field", "builtin")]




class Checker(TablesMixin, TypesMixin, StrataMixin):
    """One run of the checker over a KB: every error and warning, then :class:`Checked`.

    The passes live in three mixins, one concern each: :mod:`.check_tables` (symbol
    tables), :mod:`.check_types` (types, safety, per-entry checks) and
    :mod:`.check_strata` (stratification, unbounded recursion, reachability).
    """

    def __init__(self, kb: ir.KB, sources: SourceCache | None = None):
        self.kb = kb
        if sources is None:
            sources = SourceCache()
            for name, text in kb.texts.items():
                sources.add(name, text)
        self.sources = sources
        self.diags: list[Diagnostic] = []
        self.key = ""

    # ------------------------------------------------------------ reporting
    def err(self, code: str, msg: str, span: Span | None, key: str | None = None, notes=()) -> None:
        self.diags.append(Diagnostic(code, msg, span, key or self.key, "error", list(notes)))

    def warn(self, code: str, msg: str, span: Span | None, key: str | None = None) -> None:
        self.diags.append(Diagnostic(code, msg, span, key or self.key, "warning"))

    def run(self) -> Checked:
        self.build_tables()
        for e in self.kb.entries:
            self.key = e.key
            if isinstance(e, ir.TypeDef):
                if e.parent is not None:
                    self.type_known(e.parent, e.span)
                    if e.name in self.ancestors(e.parent):
                        self.err("type-cycle", f"type {e.name} is its own ancestor", e.span)
            elif isinstance(e, ir.ObjectDef):
                self.type_known(e.type, e.span)
            elif isinstance(e, (ir.Raw, ir.Primitive)):
                for t in e.types:
                    self.type_known(t, e.span)
            elif isinstance(e, ir.Relation):
                self.check_relation(e)
            elif isinstance(e, ir.Threshold):
                if e.lo > e.hi:
                    self.err("threshold-bounds", f"threshold {e.name} has empty bounds [{e.lo}, {e.hi}]", e.span)
                elif not e.lo <= e.value <= e.hi:
                    self.err("threshold-bounds", f"threshold {e.name} = {e.value} is outside its bounds [{e.lo}, {e.hi}]", e.span)
                if e.name in self.sigs or e.name in self.objects:
                    self.err("duplicate-key", f"threshold {e.name} clashes with a predicate or object of that name", e.span)
            elif isinstance(e, ir.Skill):
                self.check_skill(e)
            elif isinstance(e, ir.Operator):
                self.check_operator(e)
            elif isinstance(e, ir.Rule):
                self.check_behaviour(e.guard, e.action, e.span)
            elif isinstance(e, ir.Recovery):
                if e.monitor not in self.monitors:
                    self.err("unknown-monitor", f"recovery {e.name} is for {e.monitor}, which is no monitor", e.span, notes=self._suggest(e.monitor, self.monitors))
                self.check_behaviour(e.guard, e.action, e.span)
            elif isinstance(e, ir.Monitor):
                self.check_monitor(e)
            elif isinstance(e, ir.Task):
                self.check_task(e)
        self.key = ""
        self.stratification()
        self.reachability()
        errors = [d for d in self.diags if d.severity == "error"]
        if errors:
            raise KBTypeError(self.diags, self.sources)
        gated: dict[str, list[tuple[str, str]]] = {}
        for t in self.tasks.values():
            for s in t.steps:
                if s.rule:
                    gated.setdefault(s.rule, []).append((t.name, s.name))
        return Checked(
            kb=self.kb,
            signatures=self.sigs,
            thresholds=self.thresholds,
            types=self.types,
            objects=self.objects,
            skills=self.skills,
            operators=self.operators,
            primitives=self.primitives,
            rules=self.rules,
            recoveries=self.recoveries,
            monitors=self.monitors,
            tasks=self.tasks,
            gated=gated,
            warnings=[d for d in self.diags if d.severity == "warning"],
        )


def check(kb: ir.KB, sources: SourceCache | None = None) -> Checked:
    """Type-check a KB; raise :class:`KBTypeError` listing every error."""
    return Checker(kb, sources).run()
