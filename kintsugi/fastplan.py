"""Values, terms and clause-body plans of the fast path (:mod:`kintsugi.fastpath`).

Values are plain Python: ``int``; ``str`` for a symbolic constant; :class:`Text` for a
string; ``(name, arg, ...)`` tuples for compound terms; :data:`SUP`/:data:`INF`. They
compare in clingo's symbol order (:func:`order_key`) and compute with clingo's
arithmetic (:func:`_arith`). A :class:`Plan` is a clause body put in evaluation order.
"""

from __future__ import annotations

import re
from typing import Any, Callable, Iterable

import clingo

from . import ir

IDENT_RE = re.compile(r"[a-z_][A-Za-z0-9_']*\Z")
INT_MIN, INT_MAX = -(2**31), 2**31 - 1
CAND = "k_fires#"  # dependency-graph node of one candidate's k_fires atoms


class Unsupported(Exception):
    """A program or state the fast path does not evaluate; the engine uses clingo."""


class Text:
    """A string value, kept apart from symbolic constants (plain ``str``)."""

    __slots__ = ("s",)

    def __init__(self, s: str) -> None:
        self.s = s

    def __eq__(self, o: object) -> bool:
        return type(o) is Text and o.s == self.s  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(("k_text", self.s))


class _Bound:
    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name


SUP, INF = _Bound("#sup"), _Bound("#inf")


def order_key(v: Any) -> tuple:
    """clingo's symbol order: #inf < numbers < constants < strings < compound terms (by
    arity, then name, then arguments) < #sup."""
    t = type(v)
    if t is int:
        return (1, v)
    if t is str:
        return (2, v)
    if t is Text:
        return (3, v.s)
    if t is tuple:
        return (4, len(v) - 1, v[0], tuple(order_key(x) for x in v[1:]))
    return (0,) if v is INF else (5,)


def _less(a: Any, b: Any) -> bool:
    if type(a) is int and type(b) is int:
        return a < b
    return order_key(a) < order_key(b)


def _cmp(op: str, a: Any, b: Any) -> bool:
    if op == "=":
        return a == b
    if op == "!=":
        return a != b
    if op == "<":
        return _less(a, b)
    if op == "<=":
        return a == b or _less(a, b)
    if op == ">":
        return _less(b, a)
    return a == b or _less(b, a)


def _int(x: int) -> int:
    if x < INT_MIN or x > INT_MAX:
        raise Unsupported("integer outside clingo's 32-bit range")
    return x


def _aggval(fn: str, elems: set) -> Any:
    """The value of ``#count``/``#sum``/``#min``/``#max`` over a set of element tuples."""
    if fn == "count":
        return len(elems)
    if fn == "sum":
        return _int(sum(t[0] for t in elems if type(t[0]) is int))
    if not elems:
        return SUP if fn == "min" else INF
    firsts = [t[0] for t in elems]
    best = firsts[0]
    for v in firsts[1:]:
        if (fn == "min" and _less(v, best)) or (fn == "max" and _less(best, v)):
            best = v
    return best


def _arith(op: str, x: Any, y: Any) -> Any:
    if type(x) is not int or type(y) is not int:
        return None
    if op == "+":
        return _int(x + y)
    if op == "-":
        return _int(x - y)
    if op == "*":
        return _int(x * y)
    if y == 0:
        return None
    q = abs(x) // abs(y)
    if (x < 0) != (y < 0):
        q = -q
    return q if op == "/" else x - q * y


# ------------------------------------------------------------------ values <-> clingo


_STRS: dict[str, Any] = {}


def state_value(v: Any) -> Any:
    """A state-fact argument as the engine renders it (``value_to_asp``), as a value."""
    if type(v) is int:
        return _int(v)
    if type(v) is str:
        got = _STRS.get(v)
        if got is None:
            if len(_STRS) > 100_000:
                _STRS.clear()
            got = _STRS[v] = v if IDENT_RE.match(v) and not v.startswith("k_") else Text(v)
        return got
    if isinstance(v, str):
        return v if IDENT_RE.match(v) and not v.startswith("k_") else Text(v)
    if isinstance(v, tuple) and v and isinstance(v[0], str) and IDENT_RE.match(v[0]):
        return (v[0], *(state_value(x) for x in v[1:])) if len(v) > 1 else v[0]
    raise Unsupported(f"state value {v!r}")


def to_symbol(v: Any) -> clingo.Symbol:
    t = type(v)
    if t is int:
        return clingo.Number(v)
    if t is str:
        return clingo.Function(v)
    if t is tuple:
        return clingo.Function(v[0], [to_symbol(x) for x in v[1:]])
    if t is Text:
        return clingo.String(v.s)
    return clingo.Supremum if v is SUP else clingo.Infimum


def from_symbol(s: clingo.Symbol) -> Any:
    t = s.type
    if t == clingo.SymbolType.Number:
        return s.number
    if t == clingo.SymbolType.String:
        return Text(s.string)
    if t == clingo.SymbolType.Function:
        if not s.positive:
            raise Unsupported("classical negation")
        args = s.arguments
        return (s.name, *(from_symbol(a) for a in args)) if args else s.name
    return SUP if t == clingo.SymbolType.Supremum else INF


# ------------------------------------------------------------------ terms

Env = dict
Fn = Callable[[Env], Any]


def _const(t: ir.Term) -> Any:
    if isinstance(t, ir.Int):
        return _int(t.value)
    if isinstance(t, ir.Const):
        return t.name
    if isinstance(t, ir.Str):
        return Text(t.value)
    raise TypeError(t)


def _tvars(t: ir.Term) -> set[str]:
    return {v.name for v in ir.term_vars(t)}


def term_fn(t: ir.Term) -> Fn:
    """env -> value, or None when a variable is unbound or the arithmetic is undefined."""
    if isinstance(t, ir.Var):
        if t.anonymous:
            raise Unsupported("`_` outside an atom")
        n = t.name
        return lambda env: env.get(n)
    if isinstance(t, (ir.Int, ir.Const, ir.Str)):
        v = _const(t)
        return lambda env: v
    if isinstance(t, ir.Func):
        name, fns = t.name, [term_fn(a) for a in t.args]

        def func(env: Env) -> Any:
            vals = [f(env) for f in fns]
            return None if None in vals else (name, *vals)

        return func
    if isinstance(t, ir.BinOp):
        op, lf, rf = t.op, term_fn(t.left), term_fn(t.right)

        def binop(env: Env) -> Any:
            a, b = lf(env), rf(env)
            return None if a is None or b is None else _arith(op, a, b)

        return binop
    if isinstance(t, ir.Neg):
        inner = term_fn(t.term)

        def neg(env: Env) -> Any:
            a = inner(env)
            if a is None:
                return None
            if type(a) is int:
                return _int(-a)
            raise Unsupported("classical negation of a term")

        return neg
    raise Unsupported(f"term {t.dsl()}")


def _match(t: ir.Term, v: Any, env: Env) -> bool:
    """Unify pattern ``t`` with value ``v``, extending ``env`` in place."""
    if isinstance(t, ir.Var):
        if t.anonymous:
            return True
        have = env.get(t.name)
        if have is None:
            env[t.name] = v
            return True
        return have == v
    if isinstance(t, (ir.Int, ir.Const, ir.Str)):
        return _const(t) == v
    if isinstance(t, ir.Func):
        if type(v) is not tuple or v[0] != t.name or len(v) != len(t.args) + 1:
            return False
        return all(_match(a, x, env) for a, x in zip(t.args, v[1:]))
    free = [n for n in _tvars(t) if n not in env]
    if not free:
        return term_fn(t)(env) == v
    return _invert(t, v, env)


def _invert(t: ir.Term, v: Any, env: Env) -> bool:
    """Solve ``t = v`` for the one unbound variable of a linear term, as the grounder does."""
    if isinstance(t, ir.Var):
        return _match(t, v, env)
    if type(v) is not int:
        return False
    if isinstance(t, ir.Neg):
        return _invert(t.term, -v, env)
    if isinstance(t, ir.BinOp) and t.op in ("+", "-", "*"):
        lfree = any(n not in env for n in _tvars(t.left))
        rfree = any(n not in env for n in _tvars(t.right))
        if lfree == rfree:
            raise Unsupported(f"cannot solve {t.dsl()}")
        known = term_fn(t.right if lfree else t.left)(env)
        unknown = t.left if lfree else t.right
        if type(known) is not int:
            return False
        if t.op == "+":
            return _invert(unknown, v - known, env)
        if t.op == "-":
            return _invert(unknown, v + known if lfree else known - v, env)
        if known == 0 or v % known:
            return False
        return _invert(unknown, v // known, env)
    raise Unsupported(f"cannot solve {t.dsl()}")


def _ground_term(t: ir.Term, bound: set[str]) -> bool:
    return not ir.has_anonymous(t) and _tvars(t) <= bound


# ------------------------------------------------------------------ plans

POS, NEG, CMP, ASSIGN, AGG, FIRES = range(6)


def _key(a: ir.Atom, prev: bool) -> tuple:
    return ("prev:" + a.pred if prev else a.pred, a.arity)


def _lvars(l: ir.Literal) -> set[str]:
    if isinstance(l, ir.AtomLit):
        return {v.name for v in ir.term_vars_many(l.atom.args)}
    out: set[str] = set()
    for side in (l.left, l.right):  # type: ignore[union-attr]
        if not isinstance(side, ir.Aggregate):
            out |= _tvars(side)
    return out


def _agg_vars(a: ir.Aggregate) -> set[str]:
    out = {v.name for v in ir.term_vars_many(a.terms)}
    for l in a.body:
        out |= _lvars(l)
    return out


class Plan:
    """A clause body ordered for evaluation: positive atoms as generators, every other
    literal as soon as its variables are bound, aggregates after the positive atoms."""

    def __init__(self, body: Iterable[ir.Literal], bound: set[str], outside: set[str] = frozenset()):  # type: ignore[assignment]
        self.steps: list[tuple] = []
        #: the body literals in the order chosen (kintsugi.fastcode writes them in this order)
        self.order: list[ir.Literal] = []
        self.reads: set[tuple] = set()
        self.negreads: set[tuple] = set()
        pending = list(body)
        bound = set(bound)
        while pending:
            positives = [l for l in pending if isinstance(l, ir.AtomLit) and not l.negated]
            pick = None
            for l in pending:
                if self._ready(l, bound, not positives, outside):
                    pick = l
                    break
            if pick is None:
                if not positives:
                    raise Unsupported("a clause the fast path cannot order")
                pick = max(positives, key=lambda l: sum(_ground_term(a, bound) for a in l.atom.args))
            pending.remove(pick)
            self.order.append(pick)
            self._add(pick, bound, outside)

    def _ready(self, l: ir.Literal, bound: set[str], positives_done: bool, outside: set[str]) -> bool:
        if isinstance(l, ir.TrueLit):
            return True
        if isinstance(l, ir.AtomLit):
            return l.negated and _lvars(l) <= bound
        aggs = [s for s in (l.left, l.right) if isinstance(s, ir.Aggregate)]
        if aggs:
            if not positives_done:
                return False
            other = l.right if aggs[0] is l.left else l.left
            globals_ = _agg_vars(aggs[0]) & (outside | bound)
            if not globals_ <= bound:
                return False
            return _tvars(other) <= bound or (l.op == "=" and isinstance(other, ir.Var))
        if _lvars(l) <= bound:
            return True
        if l.op == "=":
            for a, b in ((l.left, l.right), (l.right, l.left)):
                if isinstance(a, ir.Var) and not a.anonymous and a.name not in bound and _tvars(b) <= bound:
                    return True
        return False

    def _add(self, l: ir.Literal, bound: set[str], outside: set[str]) -> None:
        if isinstance(l, ir.TrueLit):
            return
        if isinstance(l, ir.AtomLit):
            key = _key(l.atom, l.prev)
            args = l.atom.args
            if l.negated:
                self.negreads.add(key)
                if all(_ground_term(a, bound) for a in args):
                    self.steps.append((NEG, key, tuple(term_fn(a) for a in args), None))
                else:
                    self.steps.append((NEG, key, None, args))
                return
            if key == ("k_fires", 3) and isinstance(args[0], ir.Int) and not l.prev:
                self.reads.add((CAND, args[0].value))
                self.steps.append((FIRES, args[0].value, _matcher([(1, args[1]), (2, args[2])], bound), None))
            else:
                self.reads.add(key)
                pos = tuple(i for i, a in enumerate(args) if _ground_term(a, bound))
                free = tuple(i for i in range(len(args)) if i not in pos)
                self.steps.append((POS, key, pos, tuple(term_fn(args[i]) for i in pos), _matcher([(j, args[j]) for j in free], bound), None))
            bound |= _lvars(l)
            return
        aggs = [s for s in (l.left, l.right) if isinstance(s, ir.Aggregate)]
        if aggs:
            agg = aggs[0]
            left_is_agg = agg is l.left
            other = l.right if left_is_agg else l.left
            inner = Plan(agg.body, bound & _agg_vars(agg))
            self.reads |= inner.reads
            self.negreads |= inner.reads | inner.negreads  # an aggregate reads a complete relation
            spec = (agg.fn, tuple(term_fn(t) for t in agg.terms), inner)
            if l.op == "=" and isinstance(other, ir.Var) and other.name not in bound:
                self.steps.append((AGG, spec, "assign", other.name, left_is_agg))
                bound.add(other.name)
            else:
                self.steps.append((AGG, spec, l.op, term_fn(other), left_is_agg))
            return
        if not _lvars(l) <= bound:
            for a, b in ((l.left, l.right), (l.right, l.left)):
                if isinstance(a, ir.Var) and a.name not in bound and _tvars(b) <= bound:
                    self.steps.append((ASSIGN, a.name, term_fn(b), None))
                    bound.add(a.name)
                    return
            raise Unsupported(f"comparison {l.dsl()}")  # pragma: no cover - _ready prevents it
        self.steps.append((CMP, l.op, term_fn(l.left), term_fn(l.right)))

    def run(self, ev: Any, env: Env) -> list[Env]:
        """Every extension of ``env`` that satisfies the body (breadth first)."""
        envs = [env]
        for st in self.steps:
            kind = st[0]
            out: list[Env] = []
            if kind == POS:
                _k, key, pos, fns, match, _ = st
                rel = ev.rel(key)
                if not rel.tuples:
                    return []
                if pos:
                    for e in envs:
                        vals = tuple(f(e) for f in fns)
                        if None not in vals:
                            for tup in rel.lookup(pos, vals):
                                e2 = match(tup, e)
                                if e2 is not None:
                                    out.append(e2)
                else:
                    rows = rel.tuples
                    for e in envs:
                        for tup in rows:
                            e2 = match(tup, e)
                            if e2 is not None:
                                out.append(e2)
            elif kind == CMP:
                op, lf, rf = st[1], st[2], st[3]
                for e in envs:
                    a, b = lf(e), rf(e)
                    if a is not None and b is not None and _cmp(op, a, b):
                        out.append(e)
            elif kind == ASSIGN:
                name, f = st[1], st[2]
                for e in envs:
                    v = f(e)
                    if v is not None:
                        e2 = dict(e)
                        e2[name] = v
                        out.append(e2)
            elif kind == NEG:
                rel = ev.rel(st[1])
                if not rel.tuples:
                    continue
                if st[2] is not None:
                    fns, tuples = st[2], rel.tuples
                    for e in envs:
                        vals = tuple(f(e) for f in fns)
                        if None not in vals and vals not in tuples:
                            out.append(e)
                else:
                    pats = st[3]
                    for e in envs:
                        if not any(all(_match(a, v, dict(e)) for a, v in zip(pats, tup)) for tup in rel.tuples):
                            out.append(e)
            elif kind == AGG:
                (fn, tfns, inner), op, other, left_is_agg = st[1], st[2], st[3], st[4]
                for e in envs:
                    val = ev.aggregate(fn, tfns, inner, e)
                    if op == "assign":
                        e2 = dict(e)
                        e2[other] = val
                        out.append(e2)
                    else:
                        o = other(e)
                        if o is not None and (_cmp(op, val, o) if left_is_agg else _cmp(op, o, val)):
                            out.append(e)
            else:  # FIRES: one candidate's instances
                match = st[2]
                rows = ev.fires(st[1])
                for e in envs:
                    for tup in rows:
                        e2 = match(tup, e)
                        if e2 is not None:
                            out.append(e2)
            envs = out
            if not envs:
                return envs
        return envs


def _matcher(items: list[tuple[int, ir.Term]], bound: set[str]) -> Callable[[tuple, Env], Env | None]:
    """(tuple, env) -> the extended env, or None: binds first occurrences directly and
    checks the rest; compound and arithmetic patterns go through :func:`_match`."""
    binds: list[tuple[int, str]] = []
    checks: list[tuple[int, str]] = []
    consts: list[tuple[int, Any]] = []
    complex_: list[tuple[int, ir.Term]] = []
    seen = set(bound)
    for j, t in items:
        if isinstance(t, ir.Var):
            if t.anonymous:
                continue
            if t.name in seen:
                checks.append((j, t.name))
            else:
                binds.append((j, t.name))
                seen.add(t.name)
        elif isinstance(t, (ir.Int, ir.Const, ir.Str)):
            consts.append((j, _const(t)))
        else:
            complex_.append((j, t))
    if complex_:
        # keep the literal's own order: a compound pattern may bind what a later one reads
        def slow(tup: tuple, env: Env) -> Env | None:
            e2 = dict(env)
            for j, t in items:
                if not _match(t, tup[j], e2):
                    return None
            return e2

        return slow
    if not checks and not consts:
        if len(binds) == 1:
            (j0, n0), = binds

            def bind1(tup: tuple, env: Env) -> Env | None:
                e2 = dict(env)
                e2[n0] = tup[j0]
                return e2

            return bind1

    def match(tup: tuple, env: Env) -> Env | None:
        for j, v in consts:
            if tup[j] != v:
                return None
        e2 = dict(env)
        for j, n in binds:
            e2[n] = tup[j]
        for j, n in checks:
            if e2[n] != tup[j]:
                return None
        return e2

    return match


class Rel:
    """A relation: a set of argument tuples and indexes on bound positions, built on demand."""

    __slots__ = ("tuples", "_idx", "syms")

    def __init__(self, tuples: set | None = None) -> None:
        self.tuples: set = tuples if tuples is not None else set()
        #: position tuple -> index, made on the first lookup (most relations are never indexed)
        self._idx: dict | None = None
        #: the atoms as clingo symbols in clingo's order, once asked for (FastModel)
        self.syms: list | None = None

    def lookup(self, pos: tuple[int, ...], vals: tuple) -> list:
        return self.index(pos).get(vals, ())

    def index(self, pos: tuple[int, ...]) -> dict:
        """The tuples by their values at ``pos`` (built on first use, dropped when the relation grows)."""
        idxs = self._idx
        if idxs is None:
            idxs = self._idx = {}
        idx = idxs.get(pos)
        if idx is None:
            idx = {}
            if len(pos) == 1:  # the key tuples written out for one and two positions
                (p0,) = pos
                for t in self.tuples:
                    idx.setdefault((t[p0],), []).append(t)
            elif len(pos) == 2:
                p0, p1 = pos
                for t in self.tuples:
                    idx.setdefault((t[p0], t[p1]), []).append(t)
            else:
                for t in self.tuples:
                    idx.setdefault(tuple([t[p] for p in pos]), []).append(t)
            idxs[pos] = idx
        return idx

    def grew(self) -> None:
        """The tuples changed: drop the indexes."""
        self._idx = None


EMPTY = Rel()
