"""Proof trees and why-not explanations, built in Python from a solved model.

clingo gives the set of true atoms; this module walks the compiled clauses
(:class:`kintsugi.compiler.CClause`) over that set to find, for the winning action
only, a support of minimum height for every derived atom (iterative deepening, so a
recursive predicate never yields a cyclic "proof"), and for the rules that did not
fire, the first body literal that blocked them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Iterator

import clingo

from . import ir
from .compiler import CClause, asp_lit

Sub = dict[str, clingo.Symbol]
JOIN_LIMIT = 20000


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


# ------------------------------------------------------------------ model index


class Model:
    """The true atoms of a ground stratified program, read lazily from clingo.

    After grounding, every true atom of a stratified program is a fact of
    ``ctl.symbolic_atoms``; atoms are converted to Python only per signature, on demand.
    ``inputs`` are the predicates given as state facts (S0 raw facts and ``prev``).
    """

    def __init__(self, ctl, inputs: set[str]):
        self.ctl = ctl
        self.inputs = inputs
        self._sig: dict[tuple[str, int], list[clingo.Symbol]] = {}
        self._args: dict[clingo.Symbol, tuple[clingo.Symbol, ...]] = {}
        self._prev: dict[tuple[str, int], list[clingo.Symbol]] | None = None

    def _by_signature(self, pred: str, arity: int) -> list[clingo.Symbol]:
        key = (pred, arity)
        out = self._sig.get(key)
        if out is None:
            out = sorted(a.symbol for a in self.ctl.symbolic_atoms.by_signature(pred, arity) if a.is_fact)
            self._sig[key] = out
        return out

    def args(self, sym: clingo.Symbol) -> tuple[clingo.Symbol, ...]:
        """``sym.arguments``, memoised (each access through the C API builds new objects)."""
        a = self._args.get(sym)
        if a is None:
            a = tuple(sym.arguments)
            self._args[sym] = a
        return a

    def lookup(self, pred: str, arity: int, prev: bool = False) -> list[clingo.Symbol]:
        if not prev:
            return self._by_signature(pred, arity)
        if self._prev is None:
            self._prev = {}
            for s in self._by_signature("prev", 1):
                inner = s.arguments[0]
                if inner.type == clingo.SymbolType.Function:
                    self._prev.setdefault((inner.name, len(inner.arguments)), []).append(inner)
        return self._prev.get((pred, arity), [])

    def holds(self, sym: clingo.Symbol) -> bool:
        a = self.ctl.symbolic_atoms[sym]
        return a is not None and a.is_fact

    def is_input(self, sym: clingo.Symbol) -> bool:
        return sym.name in self.inputs and self.holds(sym)


# ------------------------------------------------------------------ terms


def const_symbol(t: ir.Term) -> clingo.Symbol | None:
    if isinstance(t, ir.Int):
        return clingo.Number(t.value)
    if isinstance(t, ir.Const):
        return clingo.Function(t.name)
    if isinstance(t, ir.Str):
        return clingo.String(t.value)
    return None


def evaluate(t: ir.Term, sub: Sub) -> clingo.Symbol | None:
    """Value of a term under a substitution, or None when unbound or undefined."""
    if isinstance(t, ir.Var):
        return None if t.anonymous else sub.get(t.name)
    c = const_symbol(t)
    if c is not None:
        return c
    if isinstance(t, ir.Func):
        args = [evaluate(a, sub) for a in t.args]
        if any(a is None for a in args):
            return None
        return clingo.Function(t.name, args)  # type: ignore[arg-type]
    if isinstance(t, (ir.BinOp, ir.Neg)):
        if isinstance(t, ir.Neg):
            v = evaluate(t.term, sub)
            return clingo.Number(-v.number) if v is not None and v.type == clingo.SymbolType.Number else None
        a, b = evaluate(t.left, sub), evaluate(t.right, sub)
        if a is None or b is None or a.type != clingo.SymbolType.Number or b.type != clingo.SymbolType.Number:
            return None
        x, y = a.number, b.number
        if t.op == "+":
            return clingo.Number(x + y)
        if t.op == "-":
            return clingo.Number(x - y)
        if t.op == "*":
            return clingo.Number(x * y)
        if y == 0:
            return None
        q = abs(x) // abs(y) * (1 if (x >= 0) == (y >= 0) else -1)  # clingo truncates toward zero
        return clingo.Number(q if t.op == "/" else x - q * y)
    return None


def unify(t: ir.Term, s: clingo.Symbol, sub: Sub) -> Sub | None:
    if isinstance(t, ir.Var):
        if t.anonymous:
            return sub
        have = sub.get(t.name)
        if have is None:
            out = dict(sub)
            out[t.name] = s
            return out
        return sub if have == s else None
    if isinstance(t, ir.Func):
        if s.type != clingo.SymbolType.Function or s.name != t.name or len(s.arguments) != len(t.args):
            return None
        for a, b in zip(t.args, s.arguments):
            sub = unify(a, b, sub)  # type: ignore[assignment]
            if sub is None:
                return None
        return sub
    v = evaluate(t, sub)
    if v is None and isinstance(t, (ir.BinOp, ir.Neg)):
        return _solve_for(t, s, sub)  # `q(X + 1)`: the grounder solves the argument for X
    return sub if v is not None and v == s else None


def _solve_for(t: ir.Term, s: clingo.Symbol, sub: Sub) -> Sub | None:
    """Bind the one unbound variable of ``V + c``, ``V - c``, ``c - V``, ``c * V``, ``-V`` so ``t = s``."""
    if isinstance(t, ir.Var):
        return unify(t, s, sub)
    if s.type != clingo.SymbolType.Number:
        return None
    if isinstance(t, ir.Neg):
        return _solve_for(t.term, clingo.Number(-s.number), sub)
    if isinstance(t, ir.BinOp) and t.op in ("+", "-", "*"):
        lv, rv = evaluate(t.left, sub), evaluate(t.right, sub)
        if (lv is None) == (rv is None):
            return None
        known = rv if lv is None else lv
        if known.type != clingo.SymbolType.Number:
            return None
        k, n = known.number, s.number
        if t.op == "+":
            target = n - k
        elif t.op == "-":
            target = n + k if lv is None else k - n
        elif k == 0 or n % k:
            return None
        else:
            target = n // k
        return _solve_for(t.left if lv is None else t.right, clingo.Number(target), sub)
    return None


def unify_args(args: tuple[ir.Term, ...], syms, sub: Sub) -> Sub | None:
    for a, s in zip(args, syms):
        sub = unify(a, s, sub)  # type: ignore[assignment]
        if sub is None:
            return None
    return sub


def ground_atom(a: ir.Atom, sub: Sub) -> clingo.Symbol | None:
    args = [evaluate(x, sub) for x in a.args]
    if any(x is None for x in args):
        return None
    return clingo.Function(a.pred, args)  # type: ignore[arg-type]


def _vars(l: ir.Literal) -> set[str]:
    out: set[str] = set()
    if isinstance(l, ir.AtomLit):
        out = {v.name for v in ir.term_vars_many(l.atom.args)}
    elif isinstance(l, ir.Cmp):
        for side in (l.left, l.right):
            if not isinstance(side, ir.Aggregate):
                out |= {v.name for v in ir.term_vars(side)}
    return out


def _agg_outer_vars(agg: ir.Aggregate, bound: set[str]) -> set[str]:
    inner: set[str] = {v.name for v in ir.term_vars_many(agg.terms)}
    for l in agg.body:
        inner |= _vars(l)
    return inner & bound


# ------------------------------------------------------------------ joins


def _compare(op: str, a: clingo.Symbol, b: clingo.Symbol) -> bool:
    if op == "=":
        return a == b
    if op == "!=":
        return a != b
    if op == "<":
        return a < b
    if op == "<=":
        return a <= b
    if op == ">":
        return a > b
    return a >= b


def _aggregate(agg: ir.Aggregate, model: Model, sub: Sub) -> clingo.Symbol | None:
    frontier, _ = join(agg.body, model, sub)
    tuples = set()
    for s in frontier:
        vals = tuple(evaluate(t, s) for t in agg.terms)
        if all(v is not None for v in vals):
            tuples.add(vals)
    if agg.fn == "count":
        return clingo.Number(len(tuples))
    if agg.fn == "sum":  # clingo's #sum ignores non-integer weights
        return clingo.Number(sum(t[0].number for t in tuples if t[0].type == clingo.SymbolType.Number))  # type: ignore[union-attr]
    # #min/#max range over every symbol, in clingo's symbol order; empty sets give #sup/#inf
    firsts = [t[0] for t in tuples]
    if not firsts:
        return clingo.Supremum if agg.fn == "min" else clingo.Infimum
    return min(firsts) if agg.fn == "min" else max(firsts)  # type: ignore[type-var]


def _filter(l: ir.Literal, model: Model, sub: Sub) -> list[Sub]:
    """Apply a non-generating literal (negation, comparison, assignment) to one substitution."""
    if isinstance(l, ir.TrueLit):
        return [sub]
    if isinstance(l, ir.AtomLit):  # negative
        g = ground_atom(l.atom, sub)
        if g is None:  # `not p(_, X)`: no atom may match the pattern
            for sym in model.lookup(l.atom.pred, l.atom.arity, l.prev):
                if unify_args(l.atom.args, sym.arguments, sub) is not None:
                    return []
            return [sub]
        target = clingo.Function("prev", [g]) if l.prev else g
        return [] if model.holds(target) else [sub]
    assert isinstance(l, ir.Cmp)
    left = _aggregate(l.left, model, sub) if isinstance(l.left, ir.Aggregate) else evaluate(l.left, sub)
    right = _aggregate(l.right, model, sub) if isinstance(l.right, ir.Aggregate) else evaluate(l.right, sub)
    if l.op == "=":
        if left is None and isinstance(l.left, ir.Var) and right is not None:
            return [{**sub, l.left.name: right}]
        if right is None and isinstance(l.right, ir.Var) and left is not None:
            return [{**sub, l.right.name: left}]
    if left is None or right is None:
        return []
    return [sub] if _compare(l.op, left, right) else []


def _ready(l: ir.Literal, bound: set[str], positives_done: bool = False) -> bool:
    if isinstance(l, ir.Cmp) and l.op == "=":
        sides = [l.left, l.right]
        for a, b in (sides, sides[::-1]):
            if isinstance(a, ir.Var) and not isinstance(b, ir.Aggregate) and {v.name for v in ir.term_vars(b)} <= bound:
                return True
            if isinstance(a, ir.Var) and isinstance(b, ir.Aggregate):
                return positives_done  # the aggregate's global variables come from the positive literals
    if isinstance(l, ir.Cmp):
        for side in (l.left, l.right):
            if isinstance(side, ir.Aggregate):
                return positives_done and _vars(l) <= bound  # aggregates wait for every positive literal
    return _vars(l) <= bound


def join(body: tuple[ir.Literal, ...], model: Model, sub: Sub, limit: int = JOIN_LIMIT) -> tuple[list[Sub], ir.Literal | None]:
    """All substitutions extending ``sub`` that satisfy ``body``, and the literal that
    emptied the frontier (None when some substitution survives)."""
    frontier = [sub]
    bound = set(sub)
    pending = list(body)
    positives = [l for l in pending if isinstance(l, ir.AtomLit) and not l.negated]
    others = [l for l in pending if l not in positives]

    def flush(final: bool) -> ir.Literal | None:
        nonlocal frontier
        progress = True
        forced = False
        while progress:
            progress = False
            for l in list(others):
                if forced or _ready(l, bound, final):
                    others.remove(l)
                    nxt: list[Sub] = []
                    for s in frontier:
                        nxt.extend(_filter(l, model, s))
                    frontier = nxt
                    if isinstance(l, ir.Cmp) and l.op == "=":
                        for side in (l.left, l.right):
                            if isinstance(side, ir.Var) and not side.anonymous:
                                bound.add(side.name)
                    if not frontier:
                        return l
                    progress = True
            if final and not progress and others and not forced:
                forced = progress = True  # what is left never becomes ready: apply it in order
        return None

    blocked = flush(False)
    if blocked is not None:
        return [], blocked
    for l in positives:
        nxt = []
        ground = all(not (set(v.name for v in ir.term_vars(a)) - bound) and not ir.has_anonymous(a) for a in l.atom.args)
        if ground:  # every argument is bound: membership tests instead of a scan
            for s in frontier:
                g = ground_atom(l.atom, s)
                if g is not None and model.holds(clingo.Function("prev", [g]) if l.prev else g):
                    nxt.append(s)
            frontier = nxt
            if not frontier:
                return [], l
            blocked = flush(False)
            if blocked is not None:
                return [], blocked
            continue
        cands = model.lookup(l.atom.pred, l.atom.arity, l.prev)
        for s in frontier:
            for sym in cands:
                r = unify_args(l.atom.args, model.args(sym), s)
                if r is not None:
                    nxt.append(r)
                    if len(nxt) > limit:
                        break
        frontier = nxt
        bound |= _vars(l)
        if not frontier:
            return [], l
        blocked = flush(False)
        if blocked is not None:
            return [], blocked
    blocked = flush(True)
    if blocked is not None:
        return [], blocked
    return frontier, None


# ------------------------------------------------------------------ proofs


def atom_text(sym: clingo.Symbol) -> str:
    return str(sym)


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
                r = unify(t, s, seed)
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
            v = _aggregate(t, model, sub)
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


def blocking_literal(clause: CClause, model: Model) -> ir.Literal | None:
    frontier, blocked = join(clause.body, model, {})
    return blocked if not frontier else None


def describe_literal(l: ir.Literal) -> str:
    if isinstance(l, ir.AtomLit):
        return l.dsl()
    return l.dsl()


__all__ = ["ProofNode", "Model", "Prover", "WhyNot", "Failure", "join", "blocking_literal", "asp_lit", "field"]
