"""The expression language of the IR (:mod:`kintsugi.ir`): terms, atoms, literals, clause
bodies and actions, the syntax of names and the reserved words, and substitution.

Nothing here knows about layers or entries; the KB entries (:mod:`kintsugi.ir`) are built
from these. Like every IR node they are frozen dataclasses whose spans are excluded from
equality, check their own structure when built and render themselves as DSL (``dsl()``).
Every name here is importable from :mod:`kintsugi.ir` as well (``ir.Var``, ``ir.AtomLit``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterator, Union

from .errors import Span

LNAME_RE = re.compile(r"[a-z][A-Za-z0-9_]*\Z")
VAR_RE = re.compile(r"[A-Z_][A-Za-z0-9_]*\Z")
NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
KEYWORDS = frozenset(
    "kb include source raw primitive field ground target pred relation affordance threshold "
    "type object skill operator pre eff rule priority when do monitor recover protect recovery "
    "for task step until done not prev true in".split()
)
BUILTIN_TYPES = ("int", "str", "any")
AGGREGATES = ("count", "sum", "min", "max")
CMP_OPS = ("<", "<=", ">", ">=", "=", "!=")
ARITH_OPS = ("+", "-", "*", "/", "\\")


def nospan() -> Span:
    return Span()


def check_name(kind: str, name: str, pattern: re.Pattern = LNAME_RE) -> None:
    if not isinstance(name, str) or not pattern.match(name):
        raise ValueError(f"invalid {kind} name {name!r}")
    if name in KEYWORDS:
        raise ValueError(f"{kind} name {name!r} is a reserved word")


# ---------------------------------------------------------------- terms


@dataclass(frozen=True)
class Var:
    name: str
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not VAR_RE.match(self.name):
            raise ValueError(f"invalid variable name {self.name!r}")

    def dsl(self) -> str:
        return self.name

    @property
    def anonymous(self) -> bool:
        return self.name == "_"


@dataclass(frozen=True)
class Const:
    name: str
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_name("constant", self.name)

    def dsl(self) -> str:
        return self.name


@dataclass(frozen=True)
class Int:
    value: int
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.value, int) or isinstance(self.value, bool):
            raise ValueError(f"invalid integer {self.value!r}")

    def dsl(self) -> str:
        return str(self.value)


@dataclass(frozen=True)
class Str:
    value: str
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def dsl(self) -> str:
        return quote(self.value)


@dataclass(frozen=True)
class Func:
    name: str
    args: tuple["Term", ...]
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_name("function", self.name)
        if not self.args:
            raise ValueError("a compound term needs at least one argument")

    def dsl(self) -> str:
        return f"{self.name}({', '.join(a.dsl() for a in self.args)})"


@dataclass(frozen=True)
class BinOp:
    op: str
    left: "Term"
    right: "Term"
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.op not in ARITH_OPS:
            raise ValueError(f"unknown arithmetic operator {self.op!r}")

    def dsl(self) -> str:
        return f"{_paren(self.left, self.op, False)} {self.op} {_paren(self.right, self.op, True)}"


@dataclass(frozen=True)
class Neg:
    term: "Term"
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def dsl(self) -> str:
        inner = self.term.dsl()
        return f"-{inner}" if isinstance(self.term, (Var, Int, Const, Func)) else f"-({inner})"


@dataclass(frozen=True)
class Aggregate:
    fn: str
    terms: tuple["Term", ...]
    body: tuple["Literal", ...]
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.fn not in AGGREGATES:
            raise ValueError(f"unknown aggregate {self.fn!r} (use {', '.join(AGGREGATES)})")
        if not self.terms or not self.body:
            raise ValueError("an aggregate needs terms and a body")

    def dsl(self) -> str:
        return f"{self.fn}{{{', '.join(t.dsl() for t in self.terms)} : {', '.join(l.dsl() for l in self.body)}}}"


Term = Union[Var, Const, Int, Str, Func, BinOp, Neg, Aggregate]
_PREC = {"+": 1, "-": 1, "*": 2, "/": 2, "\\": 2}


def _paren(t: Term, op: str, right: bool) -> str:
    if isinstance(t, BinOp) and (_PREC[t.op] < _PREC[op] or (right and _PREC[t.op] == _PREC[op])):
        return f"({t.dsl()})"
    return t.dsl()


def quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def term_vars(t: Term) -> Iterator[Var]:
    """Variables of a term (aggregates excluded: their variables are local)."""
    if isinstance(t, Var):
        if not t.anonymous:
            yield t
    elif isinstance(t, Func):
        for a in t.args:
            yield from term_vars(a)
    elif isinstance(t, BinOp):
        yield from term_vars(t.left)
        yield from term_vars(t.right)
    elif isinstance(t, Neg):
        yield from term_vars(t.term)


def is_ground(t: Term) -> bool:
    return not any(True for _ in term_vars(t)) and not has_anonymous(t)


def has_anonymous(t: Term) -> bool:
    """Whether ``_`` occurs in the term."""
    if isinstance(t, Var):
        return t.anonymous
    if isinstance(t, Func):
        return any(has_anonymous(a) for a in t.args)
    if isinstance(t, BinOp):
        return has_anonymous(t.left) or has_anonymous(t.right)
    if isinstance(t, Neg):
        return has_anonymous(t.term)
    return False


# ---------------------------------------------------------------- literals


@dataclass(frozen=True)
class Atom:
    pred: str
    args: tuple[Term, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_name("predicate", self.pred)

    @property
    def arity(self) -> int:
        return len(self.args)

    def dsl(self) -> str:
        if not self.args:
            return self.pred
        return f"{self.pred}({', '.join(a.dsl() for a in self.args)})"


@dataclass(frozen=True)
class AtomLit:
    atom: Atom
    negated: bool = False
    prev: bool = False
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def dsl(self) -> str:
        return ("not " if self.negated else "") + ("prev " if self.prev else "") + self.atom.dsl()


@dataclass(frozen=True)
class Cmp:
    op: str
    left: Term
    right: Term
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.op not in CMP_OPS:
            raise ValueError(f"unknown comparison {self.op!r}")

    def dsl(self) -> str:
        return f"{self.left.dsl()} {self.op} {self.right.dsl()}"


@dataclass(frozen=True)
class TrueLit:
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def dsl(self) -> str:
        return "true"


Literal = Union[AtomLit, Cmp, TrueLit]


def body_dsl(body: tuple[Literal, ...]) -> str:
    return ", ".join(l.dsl() for l in body)


@dataclass(frozen=True)
class Clause:
    head: Atom
    body: tuple[Literal, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def dsl(self) -> str:
        if not self.body:
            return f"{self.head.dsl()}."
        return f"{self.head.dsl()} :- {body_dsl(self.body)}."


@dataclass(frozen=True)
class Action:
    name: str
    args: tuple[Term, ...] = ()
    span: Span = field(default_factory=nospan, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_name("action", self.name)

    def dsl(self) -> str:
        if not self.args:
            return self.name
        return f"{self.name}({', '.join(a.dsl() for a in self.args)})"


def term_vars_many(terms) -> Iterator[Var]:
    for t in terms:
        yield from term_vars(t)


def substitute(t: Term, sub: dict) -> Term:
    """Replace variables (by name) and constants (by name, e.g. thresholds) in a term."""
    if isinstance(t, Var):
        return sub.get(t.name, t)
    if isinstance(t, Const):
        return sub.get(("const", t.name), t)
    if isinstance(t, Func):
        return Func(t.name, tuple(substitute(a, sub) for a in t.args), t.span)
    if isinstance(t, BinOp):
        return BinOp(t.op, substitute(t.left, sub), substitute(t.right, sub), t.span)
    if isinstance(t, Neg):
        return Neg(substitute(t.term, sub), t.span)
    if isinstance(t, Aggregate):
        return Aggregate(t.fn, tuple(substitute(x, sub) for x in t.terms), substitute_body(t.body, sub), t.span)
    return t


def substitute_atom(a: Atom, sub: dict) -> Atom:
    return Atom(a.pred, tuple(substitute(x, sub) for x in a.args), a.span)


def substitute_lit(l: Literal, sub: dict) -> Literal:
    if isinstance(l, AtomLit):
        return AtomLit(substitute_atom(l.atom, sub), l.negated, l.prev, l.span)
    if isinstance(l, Cmp):
        return Cmp(l.op, substitute(l.left, sub), substitute(l.right, sub), l.span)
    return l


def substitute_body(body, sub: dict) -> tuple:
    return tuple(substitute_lit(l, sub) for l in body)
