"""Clause bodies over a solved model: the :class:`Model` index of true atoms, terms
evaluated and unified under a substitution, and :func:`join`, every substitution that
satisfies a body (with the literal that emptied it when none does).

Proofs (:mod:`kintsugi.proof`), why-not explanations (:mod:`kintsugi.whynot`) and the
drill-down (:mod:`kintsugi.drilldown`) all read the model through this; it evaluates
literals as the grounder does (negation as failure, comparisons, assignments,
aggregates once every positive literal is bound).
"""

from __future__ import annotations

import clingo

from . import ir
from .compiler import CClause

Sub = dict[str, clingo.Symbol]
JOIN_LIMIT = 20000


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


def _unify_func(t: ir.Func, s: clingo.Symbol, sub: Sub, each) -> Sub | None:
    """A function term against a symbol: same name and arity, then ``each`` argument in turn."""
    if s.type != clingo.SymbolType.Function or s.name != t.name or len(s.arguments) != len(t.args):
        return None
    for a, b in zip(t.args, s.arguments):
        sub = each(a, b, sub)
        if sub is None:
            return None
    return sub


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
        return _unify_func(t, s, sub, unify)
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


def unify_seed(t: ir.Term, s: clingo.Symbol, sub: Sub) -> Sub | None:
    """Bindings a clause head's argument gives before its body is joined, or None when it cannot match.

    Like :func:`unify`, except that an arithmetic subterm it cannot solve for one variable
    (``k_args(EX + S * UX / 10000 - PX)``: several unbound variables, or ``/``) binds nothing
    instead of failing: the body's join binds its variables and the head is then checked
    as a whole, so the seed only prunes."""
    if isinstance(t, ir.Func):
        return _unify_func(t, s, sub, unify_seed)
    if isinstance(t, (ir.BinOp, ir.Neg)) and evaluate(t, sub) is None:
        solved = unify(t, s, sub)
        return sub if solved is None else solved
    return unify(t, s, sub)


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


def literal_vars(l: ir.Literal) -> set[str]:
    out: set[str] = set()
    if isinstance(l, ir.AtomLit):
        out = {v.name for v in ir.term_vars_many(l.atom.args)}
    elif isinstance(l, ir.Cmp):
        for side in (l.left, l.right):
            if not isinstance(side, ir.Aggregate):
                out |= {v.name for v in ir.term_vars(side)}
    return out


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


def aggregate(agg: ir.Aggregate, model: Model, sub: Sub) -> clingo.Symbol | None:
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


def filter_literal(l: ir.Literal, model: Model, sub: Sub) -> list[Sub]:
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
    left = aggregate(l.left, model, sub) if isinstance(l.left, ir.Aggregate) else evaluate(l.left, sub)
    right = aggregate(l.right, model, sub) if isinstance(l.right, ir.Aggregate) else evaluate(l.right, sub)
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
                return positives_done and literal_vars(l) <= bound  # aggregates wait for every positive literal
    return literal_vars(l) <= bound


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
                        nxt.extend(filter_literal(l, model, s))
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
        bound |= literal_vars(l)
        if not frontier:
            return [], l
        blocked = flush(False)
        if blocked is not None:
            return [], blocked
    blocked = flush(True)
    if blocked is not None:
        return [], blocked
    return frontier, None


def blocking_literal(clause: CClause, model: Model) -> ir.Literal | None:
    frontier, blocked = join(clause.body, model, {})
    return blocked if not frontier else None
