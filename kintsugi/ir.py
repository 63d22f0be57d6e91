"""Typed intermediate representation of a KB.

Frozen dataclasses. Spans are carried for messages but excluded from equality, so
``parse(format(kb)) == kb`` compares meaning, not layout. Constructors check the
structural invariants (identifier syntax, arities of tuples, known kinds); the
checker (:mod:`kintsugi.checker`) does everything that needs the whole KB.

Each node renders itself as DSL text (``dsl()``); the formatter assembles those.

This module holds the KB's entries (one class per kind, with its layer), modules and
the KB; their terms, literals and clause bodies are :mod:`kintsugi.terms`, re-exported
here so that ``ir.Var`` and ``ir.Rule`` are read from one namespace.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

from .errors import Span
from .terms import (  # noqa: F401 - the expression language, read as ir.<name>
    AGGREGATES, ARITH_OPS, Action, Aggregate, Atom, AtomLit, BUILTIN_TYPES, BinOp, CMP_OPS, Clause, Cmp, Const, Func,
    Int, KEYWORDS, LNAME_RE, Literal, NAME_RE, Neg, Str, Term, TrueLit, VAR_RE, Var, body_dsl, check_name,
    has_anonymous, is_ground, nospan, quote, substitute, substitute_atom, substitute_body, substitute_lit, term_vars,
    term_vars_many,
)


@dataclass(frozen=True)
class Param:
    var: str
    type: str
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not VAR_RE.match(self.var) or self.var == "_":
            raise ValueError(f"invalid parameter name {self.var!r}")
        check_name("type", self.type) if self.type not in BUILTIN_TYPES else None

    def dsl(self) -> str:
        return f"{self.var}: {self.type}"


@dataclass(frozen=True)
class Annotation:
    name: str
    args: tuple[Union[str, int], ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def dsl(self) -> str:
        parts = [quote(a) if isinstance(a, str) else str(a) for a in self.args]
        return f"@{self.name}({', '.join(parts)})"


# ---------------------------------------------------------------- entries

LAYER_OF_KIND = {
    "source": "S0",
    "raw": "S0",
    "primitive": "S0",
    "field": "L0",
    "ground": "L0",
    "target": "L0",
    "pred": "L1",
    "threshold": "L1",
    "type": "L2",
    "object": "L2",
    "relation": "L2",
    "affordance": "L2",
    "skill": "L3",
    "operator": "L3",
    "rule": "L4",
    "monitor": "L5",
    "recovery": "L5",
    "task": "L7",
}
LAYERS = ("S0", "L0", "L1", "L2", "L3", "L4", "L5", "L6", "L7")
RELATION_KINDS = ("field", "ground", "target", "pred", "relation", "affordance")


@dataclass(frozen=True)
class Entry:
    """Base of every KB entry. Subclasses set ``kind``."""

    name: str

    kind = "entry"

    @property
    def layer(self) -> str:
        return LAYER_OF_KIND[self.kind]

    @property
    def key(self) -> str:
        return f"{self.layer}.{self.kind}.{self.name}"

    def header_dsl(self) -> str:
        return "".join(a.dsl() + "\n" for a in getattr(self, "annotations", ()))


def _sig(types: tuple[str, ...]) -> str:
    return f"({', '.join(types)})" if types else ""


def _check_types(types: tuple[str, ...]) -> None:
    for t in types:
        if t not in BUILTIN_TYPES:
            check_name("type", t)


@dataclass(frozen=True)
class Source(Entry):
    doc: str = ""
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "source"

    def __post_init__(self) -> None:
        check_name("source", self.name)

    def dsl(self) -> str:
        doc = f" {quote(self.doc)}" if self.doc else ""
        return f"{self.header_dsl()}source {self.name}{doc}."


@dataclass(frozen=True)
class Raw(Entry):
    types: tuple[str, ...] = ()
    doc: str = ""
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "raw"

    def __post_init__(self) -> None:
        check_name("raw fact", self.name)
        _check_types(self.types)

    def dsl(self) -> str:
        doc = f" {quote(self.doc)}" if self.doc else ""
        return f"{self.header_dsl()}raw {self.name}{_sig(self.types)}{doc}."


@dataclass(frozen=True)
class Primitive(Entry):
    types: tuple[str, ...] = ()
    doc: str = ""
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "primitive"

    def __post_init__(self) -> None:
        check_name("primitive", self.name)
        _check_types(self.types)

    def dsl(self) -> str:
        doc = f" {quote(self.doc)}" if self.doc else ""
        return f"{self.header_dsl()}primitive {self.name}{_sig(self.types)}{doc}."


@dataclass(frozen=True)
class Relation(Entry):
    """A defined relation: L0 field/ground/target, L1 pred, L2 relation/affordance."""

    rkind: str = "pred"
    types: tuple[str, ...] = ()
    clauses: tuple[Clause, ...] = ()
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.rkind not in RELATION_KINDS:
            raise ValueError(f"unknown relation kind {self.rkind!r}")
        check_name(self.rkind, self.name)
        _check_types(self.types)

    @property
    def kind(self) -> str:  # type: ignore[override]
        return self.rkind

    @property
    def arity(self) -> int:
        return len(self.types)

    def dsl(self) -> str:
        head = f"{self.header_dsl()}{self.rkind} {self.name}{_sig(self.types)}"
        if not self.clauses:
            return head + "."
        inner = "\n".join(f"  {c.dsl()}" for c in self.clauses)
        return f"{head} {{\n{inner}\n}}"


@dataclass(frozen=True)
class Threshold(Entry):
    value: int = 0
    lo: int = 0
    hi: int = 0
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "threshold"

    def __post_init__(self) -> None:
        check_name("threshold", self.name)

    def dsl(self) -> str:
        return f"{self.header_dsl()}threshold {self.name} = {self.value} in [{self.lo}, {self.hi}]."


@dataclass(frozen=True)
class TypeDef(Entry):
    parent: str | None = None
    doc: str = ""
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "type"

    def __post_init__(self) -> None:
        check_name("type", self.name)
        if self.parent is not None and self.parent not in BUILTIN_TYPES:
            check_name("type", self.parent)

    def dsl(self) -> str:
        parent = f" < {self.parent}" if self.parent else ""
        doc = f" {quote(self.doc)}" if self.doc else ""
        return f"{self.header_dsl()}type {self.name}{parent}{doc}."


@dataclass(frozen=True)
class ObjectDef(Entry):
    type: str = "any"
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "object"

    def __post_init__(self) -> None:
        check_name("object", self.name)

    def dsl(self) -> str:
        return f"{self.header_dsl()}object {self.name} : {self.type}."


@dataclass(frozen=True)
class PrimCall:
    name: str
    args: tuple[Term, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def dsl(self) -> str:
        return f"{self.name}({', '.join(a.dsl() for a in self.args)})"


def _params(params: tuple[Param, ...]) -> str:
    return f"({', '.join(p.dsl() for p in params)})" if params else ""


@dataclass(frozen=True)
class Skill(Entry):
    params: tuple[Param, ...] = ()
    calls: tuple[PrimCall, ...] = ()
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "skill"

    def __post_init__(self) -> None:
        check_name("skill", self.name, NAME_RE)
        if not self.calls:
            raise ValueError(f"skill {self.name} needs at least one primitive call")

    def dsl(self) -> str:
        calls = ", ".join(c.dsl() for c in self.calls)
        return f"{self.header_dsl()}skill {self.name}{_params(self.params)} = {calls}."


@dataclass(frozen=True)
class Operator(Entry):
    params: tuple[Param, ...] = ()
    pre: tuple[Literal, ...] = ()
    eff: tuple[Literal, ...] = ()
    skill: str = ""
    skill_args: tuple[Term, ...] = ()
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "operator"

    def __post_init__(self) -> None:
        check_name("operator", self.name)
        check_name("skill", self.skill, NAME_RE)

    def dsl(self) -> str:
        lines = [f"{self.header_dsl()}operator {self.name}{_params(self.params)}"]
        if self.pre:
            lines.append(f"  pre {body_dsl(self.pre)}")
        if self.eff:
            lines.append(f"  eff {body_dsl(self.eff)}")
        args = f"({', '.join(a.dsl() for a in self.skill_args)})" if self.skill_args else ""
        lines.append(f"  skill {self.skill}{args}.")
        return "\n".join(lines)


@dataclass(frozen=True)
class Rule(Entry):
    priority: int = 0
    guard: tuple[Literal, ...] = ()
    action: Action = field(default_factory=lambda: Action("noop"))
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "rule"

    def __post_init__(self) -> None:
        check_name("rule", self.name, NAME_RE)

    def dsl(self) -> str:
        when = f" when {body_dsl(self.guard)}" if self.guard else ""
        return f"{self.header_dsl()}rule {self.name} priority {self.priority}{when} do {self.action.dsl()}."


@dataclass(frozen=True)
class Monitor(Entry):
    priority: int | None = None
    trigger: tuple[Literal, ...] = ()
    recover_rule: str | None = None
    recover_action: Action | None = None
    protect: tuple[str, ...] = ()
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "monitor"
    DEFAULT_PRIORITY = 1000

    def __post_init__(self) -> None:
        check_name("monitor", self.name, NAME_RE)
        if (self.recover_rule is None) == (self.recover_action is None):
            raise ValueError(f"monitor {self.name} needs exactly one recovery target")

    @property
    def effective_priority(self) -> int:
        return self.DEFAULT_PRIORITY if self.priority is None else self.priority

    def dsl(self) -> str:
        prio = f" priority {self.priority}" if self.priority is not None else ""
        target = self.recover_rule if self.recover_rule else f"do {self.recover_action.dsl()}"  # type: ignore[union-attr]
        protect = f" protect {', '.join(self.protect)}" if self.protect else ""
        return f"{self.header_dsl()}monitor {self.name}{prio} when {body_dsl(self.trigger)} recover {target}{protect}."


@dataclass(frozen=True)
class Recovery(Entry):
    monitor: str = ""
    priority: int = 0
    guard: tuple[Literal, ...] = ()
    action: Action = field(default_factory=lambda: Action("noop"))
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "recovery"

    def __post_init__(self) -> None:
        check_name("recovery", self.name, NAME_RE)
        check_name("monitor", self.monitor, NAME_RE)

    def dsl(self) -> str:
        when = f" when {body_dsl(self.guard)}" if self.guard else ""
        return (
            f"{self.header_dsl()}recovery {self.name} for {self.monitor} priority {self.priority}"
            f"{when} do {self.action.dsl()}."
        )


@dataclass(frozen=True)
class Step:
    name: str
    rule: str | None = None
    action: Action | None = None
    until: tuple[Literal, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_name("step", self.name)
        if (self.rule is None) == (self.action is None):
            raise ValueError(f"step {self.name} needs exactly one target (a rule name or `do action`)")

    def dsl(self) -> str:
        target = self.rule if self.rule else f"do {self.action.dsl()}"  # type: ignore[union-attr]
        until = f" until {body_dsl(self.until)}" if self.until else ""
        return f"  step {self.name} : {target}{until}"


@dataclass(frozen=True)
class Task(Entry):
    params: tuple[Param, ...] = ()
    priority: int | None = None
    when: tuple[Literal, ...] = ()
    steps: tuple[Step, ...] = ()
    done: tuple[Literal, ...] = ()
    annotations: tuple[Annotation, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)
    kind = "task"
    DEFAULT_PRIORITY = 50

    def __post_init__(self) -> None:
        check_name("task", self.name)
        if not self.steps:
            raise ValueError(f"task {self.name} needs at least one step")

    @property
    def effective_priority(self) -> int:
        return self.DEFAULT_PRIORITY if self.priority is None else self.priority

    def dsl(self) -> str:
        prio = f" priority {self.priority}" if self.priority is not None else ""
        lines = [f"{self.header_dsl()}task {self.name}{_params(self.params)}{prio} when {body_dsl(self.when)}"]
        lines += [s.dsl() for s in self.steps]
        lines.append(f"  done {body_dsl(self.done)}.")
        return "\n".join(lines)


AnyEntry = Union[
    Source, Raw, Primitive, Relation, Threshold, TypeDef, ObjectDef, Skill, Operator, Rule, Monitor, Recovery, Task
]


@dataclass(frozen=True)
class Include:
    path: str
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def dsl(self) -> str:
        return f"include {quote(self.path)}."


@dataclass(frozen=True)
class Module:
    """One parsed file: optional header, includes and entries in file order."""

    file: str = field(compare=False)
    name: str | None = None
    includes: tuple[Include, ...] = ()
    entries: tuple[AnyEntry, ...] = ()
    #: comment lines before the header, before entry i (index -> lines), and after the last entry
    preamble: tuple[str, ...] = field(default=(), compare=False)
    comments: dict = field(default_factory=dict, compare=False)
    trailing: tuple[str, ...] = field(default=(), compare=False)


@dataclass(frozen=True)
class KB:
    """A whole KB: the entries of the root file and of everything it includes, in order."""

    name: str
    entries: tuple[AnyEntry, ...]
    files: tuple[str, ...] = field(default=(), compare=False)
    #: source text of files that exist only in memory (for carets in messages)
    texts: dict = field(default_factory=dict, compare=False, repr=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_key", {})
        for e in self.entries:
            self._by_key.setdefault(e.key, e)  # type: ignore[attr-defined]

    def get(self, key: str) -> AnyEntry | None:
        return self._by_key.get(key)  # type: ignore[attr-defined]

    def by_kind(self, *kinds: str) -> list[AnyEntry]:
        return [e for e in self.entries if e.kind in kinds]

    def keys(self) -> list[str]:
        return [e.key for e in self.entries]

    def replace_entries(self, entries: tuple[AnyEntry, ...]) -> "KB":
        return KB(self.name, tuple(entries), self.files, dict(self.texts))
