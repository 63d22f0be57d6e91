"""Proof trees, built in Python from a solved model, and the why-not records.

clingo gives the set of true atoms; the :class:`Prover` walks the compiled clauses
(:class:`kintsugi.compiler.CClause`) over that set (through :mod:`kintsugi.matching`) to
find, for the winning action only, a support of minimum height for every derived atom
(iterative deepening, so a recursive predicate never yields a cyclic "proof"). The
literals that blocked the candidates that did not fire are found by :mod:`kintsugi.whynot`
and recorded here as :class:`WhyNot` and :class:`Failure`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import clingo

from . import ir
from .compiler import CClause
from .matching import JOIN_LIMIT, Model, Sub, aggregate, blocking_literal, const_symbol, evaluate, ground_atom, join, unify, unify_args, unify_seed


@dataclass(frozen=True)
class ProofNode:
    """One node of a proof: an atom or literal and the KB entry that justifies it."""

    text: str
    key: str
    kind: str  # action | derived | fact | prev | absent | compare | builtin
    children: tuple["ProofNode", ...] = ()
    where: str = ""

    def to_dict(self) -> dict:
        d = {"atom": self.text, "key": self.key, "kind": self.kind}
        if self.where:
            d["where"] = self.where
        if self.children:
            d["children"] = [c.to_dict() for c in self.children]
        return d

    def label(self) -> str:
        tag = {"fact": "state", "prev": "previous step", "absent": "absent", "compare": "holds"}.get(self.kind)
        return f"{self.text}  [{self.key}{', ' + tag if tag else ''}]"

    def render(self) -> str:
        """A text tree; a subtree already shown is printed once and then referred to."""
        lines = [self.label()]
        self._render_children(lines, "", set())
        return "\n".join(lines)

    def _render_children(self, lines: list[str], prefix: str, shown: set) -> None:
        for i, c in enumerate(self.children):
            last = i == len(self.children) - 1
            again = c.children and (c.text, c.key) in shown
            lines.append(prefix + ("└── " if last else "├── ") + c.label() + ("  (shown above)" if again else ""))
            if not again:
                if c.children:
                    shown.add((c.text, c.key))
                c._render_children(lines, prefix + ("    " if last else "│   "), shown)

    def walk(self) -> Iterator["ProofNode"]:
        yield self
        for c in self.children:
            yield from c.walk()


# ------------------------------------------------------------------ proofs


class Prover:
    def __init__(self, by_head: dict[tuple[str, int], list[CClause]], model: Model, fact_keys: dict[str, str], field_keys: dict[str, str], pred_keys: dict[str, str] | None = None):
        self.pred_keys = pred_keys or {}
        self.by_head = by_head  # see index_clauses()
        self.model = model
        self.fact_keys = fact_keys  # raw predicate -> S0 key
        self.field_keys = field_keys  # field predicate -> L0 key
        self.proven: dict[clingo.Symbol, tuple[int, ProofNode]] = {}
        self.failed: dict[clingo.Symbol, int] = {}
        self._solutions: dict[tuple[int, clingo.Symbol], list[Sub]] = {}

    def leaf(self, sym: clingo.Symbol) -> ProofNode | None:
        if sym.name == "prev" and len(sym.arguments) == 1:
            inner = sym.arguments[0]
            if self.model.is_input(sym):
                return ProofNode(f"prev {pretty(inner)}", self.field_keys.get(inner.name, f"L0.field.{inner.name}"), "prev")
            return None
        if self.model.is_input(sym):
            return ProofNode(str(sym), self.fact_keys.get(sym.name, f"S0.raw.{sym.name}"), "fact")
        return None

    def prove(self, sym: clingo.Symbol, depth: int) -> ProofNode | None:
        """A proof of ``sym`` of height <= depth, or None. Successes are memoised with their
        height and failures with the depth they failed at, so iterative deepening never
        repeats work it has already done."""
        leaf = self.leaf(sym)
        if leaf is not None:
            return leaf
        if depth <= 0:
            return None
        have = self.proven.get(sym)
        if have is not None and have[0] <= depth:
            return have[1]
        if self.failed.get(sym, 0) >= depth:
            return None
        self.failed[sym] = depth  # guards against cycles while this atom is being proven
        for clause in self.by_head.get((sym.name, len(sym.arguments)), []):
            for sub in self.solutions(clause, sym):
                found = self.children(clause, sub, depth - 1)
                if found is not None:
                    kids, height = found
                    text = _named(sym, clause) or pretty(sym)
                    node = ProofNode(text, clause.key, "derived", tuple(kids), str(clause.span) if clause.span.line else "")
                    self.proven[sym] = (height + 1, node)
                    del self.failed[sym]
                    return node
        return None

    def solutions(self, clause: CClause, sym: clingo.Symbol) -> list[Sub]:
        key = (id(clause), sym)
        cached = self._solutions.get(key)
        if cached is not None:
            return cached
        seed: Sub = {}
        out: list[Sub] = []
        for t, s in zip(clause.head.args, self.model.args(sym)):
            if isinstance(t, (ir.Var, ir.Func)) or const_symbol(t) is not None:
                r = unify_seed(t, s, seed)
                if r is None:
                    self._solutions[key] = out
                    return out
                seed = r
        frontier, _ = join(clause.body, self.model, seed)
        out = [s for s in frontier if ground_atom(clause.head, s) == sym]
        self._solutions[key] = out
        return out

    def children(self, clause: CClause, sub: Sub, depth: int) -> tuple[list[ProofNode], int] | None:
        kids: list[ProofNode] = []
        height = 0
        for l in clause.body:
            if isinstance(l, ir.AtomLit) and not l.negated:
                g = ground_atom(l.atom, sub)
                if g is None:
                    return None
                target = clingo.Function("prev", [g]) if l.prev else g
                node = self.prove(target, depth)
                if node is None:
                    return None
                kids.append(node)
                have = self.proven.get(target)
                height = max(height, have[0] if have is not None else 0)
            elif isinstance(l, ir.AtomLit):
                g = ground_atom(l.atom, sub)
                shown = pretty(g) if g is not None else partial_text(l.atom, sub)
                text = f"not {'prev ' if l.prev else ''}{shown}"
                if l.atom.pred == "k_supp" and clause.key.startswith("L5.monitor."):
                    text = f"not suppressed (no rule protected by {clause.key.rsplit('.', 1)[-1]} fired)"
                kids.append(ProofNode(text, self._pred_key(l.atom.pred, l.prev, clause.key), "absent"))
            elif isinstance(l, ir.Cmp):
                kids.append(ProofNode(_ground_cmp(l, sub, self.model), clause.key, "compare"))
        return kids, height

    def _pred_key(self, pred: str, prev: bool, default: str) -> str:
        if prev:
            return self.field_keys.get(pred, default)
        return self.pred_keys.get(pred) or default

    def best(self, sym: clingo.Symbol, max_depth: int = 64) -> ProofNode | None:
        """A proof of minimum height (iterative deepening)."""
        for d in range(1, max_depth + 1):
            node = self.prove(sym, d)
            if node is not None:
                return node
        return None

    def best_with(self, clause: CClause, sym: clingo.Symbol, max_depth: int = 64) -> tuple[ProofNode, Sub] | None:
        """The minimum-height proof of ``sym`` through one given clause, with its substitution."""
        subs = self.solutions(clause, sym)
        for d in range(0, max_depth):
            for sub in subs:
                found = self.children(clause, sub, d)
                if found is not None:
                    return ProofNode(str(sym), clause.key, "derived", tuple(found[0]), str(clause.span) if clause.span.line else ""), sub
        return None


def index_clauses(clauses: list[CClause]) -> dict[tuple[str, int], list[CClause]]:
    """The logical clauses by head signature, with positive ``_`` named (built once per engine)."""
    by_head: dict[tuple[str, int], list[CClause]] = {}
    for c in clauses:
        if c.logical:
            by_head.setdefault((c.head.pred, c.head.arity), []).append(name_anonymous(c))
    return by_head


_KINDS = {"L4.rule.": "rule", "L5.recovery.": "recovery", "L5.monitor.": "monitor", "L7.task.": "task"}


def _named(sym: clingo.Symbol, clause: CClause) -> str | None:
    """Monitor triggers and proposals named by their KB entry, not by internal numbers."""
    if sym.name == "k_trig" and clause.role == "trigger":
        return f"monitor {clause.key.rsplit('.', 1)[-1]} triggered"
    if sym.name == "k_fires" and clause.role == "fires" and len(sym.arguments) == 3:
        for prefix, kind in _KINDS.items():
            if clause.key.startswith(prefix):
                return f"{kind} {clause.key[len(prefix):]} proposes {sym.arguments[1]}"
    return None


def _args_text(s: clingo.Symbol) -> str:
    if s.name == "k_args":
        return "(" + ", ".join(str(a) for a in s.arguments) + ")"
    return ""


def pretty(sym: clingo.Symbol) -> str:
    """Readable text for the engine's internal atoms; other atoms print as clingo does."""
    a = sym.arguments
    if sym.name == "k_on" and len(a) == 2:
        return f"step {a[1]} of task {a[0]} is current"
    if sym.name == "k_cur" and len(a) == 3:
        return f"task {a[0]}{_args_text(a[2])} is at step {a[1]}"
    if sym.name == "k_task" and len(a) == 2:
        return f"task {a[0]}{_args_text(a[1])} is active"
    if sym.name == "k_tdone" and len(a) == 2:
        return f"task {a[0]}{_args_text(a[1])} is done"
    if sym.name == "k_sdone" and len(a) == 3:
        return f"step {a[1]} of task {a[0]}{_args_text(a[2])} is done"
    if sym.name == "k_trig" and len(a) == 1:
        return f"monitor #{a[0]} triggered"
    if sym.name == "k_supp" and len(a) == 1:
        return f"monitor #{a[0]} suppressed by its protected scope"
    if sym.name == "k_fires" and len(a) == 3:
        return f"candidate #{a[0]} proposes {a[1]}"
    return str(sym)


def partial_text(a: ir.Atom, sub: Sub) -> str:
    """An atom with the bound variables filled in (``placed(mug_1, _)``)."""
    if not a.args:
        return a.pred
    return f"{a.pred}({','.join(_term_text(t, sub) for t in a.args)})"


def _term_text(t: ir.Term, sub: Sub) -> str:
    v = evaluate(t, sub)
    if v is not None:
        return str(v)
    if isinstance(t, ir.Func):
        return f"{t.name}({','.join(_term_text(x, sub) for x in t.args)})"
    return t.dsl()


def name_anonymous(c: CClause) -> CClause:
    """Give each ``_`` of a positive body literal its own name, so a proof can ground it.

    Negative literals keep ``_`` (``not p(_)`` means "no p at all")."""
    counter = [0]

    def rename(t: ir.Term) -> ir.Term:
        if isinstance(t, ir.Var) and t.anonymous:
            counter[0] += 1
            return ir.Var(f"_A{counter[0]}", t.span)
        if isinstance(t, ir.Func):
            return ir.Func(t.name, tuple(rename(a) for a in t.args), t.span)
        return t

    body = []
    changed = False
    for l in c.body:
        if isinstance(l, ir.AtomLit) and not l.negated and any(ir.has_anonymous(a) for a in l.atom.args):
            l = ir.AtomLit(ir.Atom(l.atom.pred, tuple(rename(a) for a in l.atom.args), l.atom.span), False, l.prev, l.span)
            changed = True
        body.append(l)
    if not changed:
        return c
    return CClause(c.head, tuple(body), c.key, c.span, c.role)


def _ground_cmp(l: ir.Cmp, sub: Sub, model: Model) -> str:
    def show(t: ir.Term) -> str:
        if isinstance(t, ir.Aggregate):
            v = aggregate(t, model, sub)
            return f"{t.dsl()} (={v})"
        v = evaluate(t, sub)
        if v is None:
            return t.dsl()
        if isinstance(t, (ir.Var, ir.Int, ir.Const, ir.Str)):
            return str(v)
        return f"({_substituted(t, sub)} = {v})"  # (21 - 2 = 19): every variable replaced

    return f"{show(l.left)} {l.op} {show(l.right)}"


def _substituted(t: ir.Term, sub: Sub) -> str:
    if isinstance(t, ir.BinOp):
        return f"{_substituted_side(t.left, sub)} {t.op} {_substituted_side(t.right, sub)}"
    if isinstance(t, ir.Neg):
        return f"-{_substituted_side(t.term, sub)}"
    v = evaluate(t, sub)
    return str(v) if v is not None else t.dsl()


def _substituted_side(t: ir.Term, sub: Sub) -> str:
    return f"({_substituted(t, sub)})" if isinstance(t, (ir.BinOp, ir.Neg)) else _substituted(t, sub)


@dataclass(frozen=True)
class Failure:
    """One literal that blocked a candidate: where it is, as written, and with values."""

    where: str  # guard | precondition of operator X | monitor M | trigger | task step | ...
    literal: str  # the literal as written in the KB (``N >= patience``)
    key: str  # the KB entry it names (a predicate's key, or the rule's own)
    text: str  # what failed, with bindings and values (``stall(5): 5 >= patience (6) fails``)
    kind: str = ""  # absent | holds | compare | gate | target

    def to_dict(self) -> dict:
        return {"where": self.where, "literal": self.literal, "key": self.key, "text": self.text, "kind": self.kind}


@dataclass(frozen=True)
class WhyNot:
    """Why a candidate did not fire: every literal that blocked it, in source order."""

    key: str
    name: str
    priority: int
    literal: str
    literal_key: str
    reason: str
    failures: tuple[Failure, ...] = ()

    def to_dict(self) -> dict:
        d = {
            "key": self.key,
            "name": self.name,
            "priority": self.priority,
            "blocked_by": self.literal,
            "blocked_by_key": self.literal_key,
            "reason": self.reason,
        }
        if self.failures:
            d["failures"] = [f.to_dict() for f in self.failures]
        return d


#: the proof types, and (for code that imports them from here) the matching this module builds on
__all__ = [
    "Failure", "JOIN_LIMIT", "Model", "ProofNode", "Prover", "Sub", "WhyNot", "blocking_literal", "evaluate", "ground_atom",
    "index_clauses", "join", "name_anonymous", "partial_text", "pretty", "unify", "unify_args",
]
