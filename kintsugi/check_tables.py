"""Checker, part 1: the symbol tables (signatures, types, objects, thresholds, entries by kind).

Mixed into :class:`kintsugi.checker.Checker`; reads ``self.kb`` and fills the tables the
other passes and :class:`kintsugi.checker.Checked` use.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from . import ir
from .errors import Span

#: predicates the engine provides without a declaration
BUILTIN_FIELDS = {"did": ("any",)}
#: derived predicates the compiler defines: ``failed_effect(Op)`` holds when the previous
#: decision was operator ``Op`` and one of its ``eff`` literals does not hold now (L3)
BUILTIN_DERIVED = {"failed_effect": ("any",)}
BUILTIN_DERIVED_KEY = "L3.builtin.failed_effect"
TEMPLATE_RE = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")


@dataclass(frozen=True)
class Signature:
    name: str
    types: tuple[str, ...]
    kind: str  # raw, field, ground, target, pred, relation, affordance, builtin
    key: str


class TablesMixin:
    # ------------------------------------------------------------ tables
    def build_tables(self) -> None:
        kb = self.kb
        self.types: dict[str, str | None] = {t: None for t in ir.BUILTIN_TYPES}
        self.sigs: dict[str, Signature] = {
            n: Signature(n, t, "builtin", f"L0.field.{n}") for n, t in BUILTIN_FIELDS.items()
        }
        self.sigs.update({n: Signature(n, t, "effect", BUILTIN_DERIVED_KEY) for n, t in BUILTIN_DERIVED.items()})
        self.thresholds: dict[str, int] = {}
        self.objects: dict[str, str] = {}
        self.skills: dict[str, ir.Skill] = {}
        self.operators: dict[str, ir.Operator] = {}
        self.primitives: dict[str, ir.Primitive] = {}
        self.rules: dict[str, ir.Rule] = {}
        self.recoveries: dict[str, ir.Recovery] = {}
        self.monitors: dict[str, ir.Monitor] = {}
        self.tasks: dict[str, ir.Task] = {}
        self.clauses_of: dict[str, list[ir.Clause]] = {}
        seen_keys: dict[str, ir.AnyEntry] = {}
        behaviour_names: dict[str, str] = {}
        for e in kb.entries:
            self.key = e.key
            if e.key in seen_keys:
                first = seen_keys[e.key].span
                self.err("duplicate-key", f"{e.key} is defined twice (first at {first})", e.span)
                continue
            seen_keys[e.key] = e
            if isinstance(e, ir.TypeDef):
                if e.name in ir.BUILTIN_TYPES:
                    self.err("duplicate-key", f"type {e.name} is built in", e.span)
                self.types[e.name] = e.parent
            elif isinstance(e, (ir.Raw, ir.Relation)):
                kind = e.kind
                if e.name.startswith("k_") or e.name == "did":
                    self.err("reserved-name", "predicate names starting with k_ (and `did`) are reserved for the engine", e.span)
                    continue
                if e.name in self.sigs:
                    other = self.sigs[e.name]
                    self.err("duplicate-key", f"predicate {e.name} is already declared as {other.key}", e.span)
                    continue
                self.sigs[e.name] = Signature(e.name, e.types, kind, e.key)
                if isinstance(e, ir.Relation):
                    self.clauses_of[e.name] = list(e.clauses)
            elif isinstance(e, ir.Threshold):
                self.thresholds[e.name] = e.value
            elif isinstance(e, ir.ObjectDef):
                self.objects[e.name] = e.type
            elif isinstance(e, ir.Skill):
                self.skills[e.name] = e
            elif isinstance(e, ir.Operator):
                self.operators[e.name] = e
            elif isinstance(e, ir.Primitive):
                self.primitives[e.name] = e
            elif isinstance(e, (ir.Rule, ir.Recovery, ir.Monitor)):
                if e.name in behaviour_names:
                    self.err(
                        "duplicate-key",
                        f"name {e.name} is already used by {behaviour_names[e.name]}; rules, recovery rules "
                        "and monitors share one namespace",
                        e.span,
                    )
                    continue
                behaviour_names[e.name] = e.key
                if isinstance(e, ir.Rule):
                    self.rules[e.name] = e
                elif isinstance(e, ir.Recovery):
                    self.recoveries[e.name] = e
                else:
                    self.monitors[e.name] = e
            elif isinstance(e, ir.Task):
                self.tasks[e.name] = e

    # ------------------------------------------------------------ types
    def type_known(self, t: str, span: Span | None) -> bool:
        if t not in self.types:
            self.err("unknown-type", f"unknown type {t!r}", span, notes=self._suggest(t, self.types))
            return False
        return True

    def ancestors(self, t: str) -> list[str]:
        out = []
        seen = set()
        while t is not None and t not in seen:
            seen.add(t)
            out.append(t)
            t = self.types.get(t)  # type: ignore[assignment]
        return out

    def compatible(self, a: str, b: str) -> bool:
        if a == b or "any" in (a, b):
            return True
        if a in ("int", "str") or b in ("int", "str"):
            return False
        return a in self.ancestors(b) or b in self.ancestors(a)

    def narrower(self, a: str, b: str) -> str:
        if a == "any":
            return b
        if b == "any":
            return a
        return b if a in self.ancestors(b) else a
