"""A plain-Python reference interpreter of the KB semantics (no clingo solving): a test oracle.

It lives with the tests, not in the runtime package: nothing in ``kintsugi`` imports it.

``ReferenceInterpreter(checked).decide(state) -> RefDecision``

This is written independently of the clingo path (it does not use
:mod:`kintsugi.compiler` or :mod:`kintsugi.proof`) so the two can be checked
against each other, and it doubles as the "plain Python first-match" baseline
of the benchmarks.

Semantics (docs/DSL.md):

* L0/L1/L2 relations are evaluated bottom-up, one strongly connected component
  of the predicate dependency graph at a time (a stratum), by a naive fixpoint
  over the clauses. Strata are computed on demand, so a first-match decision
  only evaluates what the winning candidate's guards need. Negation,
  comparisons, arithmetic (clingo's: ``/`` truncates toward zero, ``\\`` takes
  the sign of the dividend, undefined terms drop the rule instance) and the
  aggregates ``count``/``sum``/``min``/``max`` (over distinct element tuples,
  ``min {}`` = ``#sup``, ``max {}`` = ``#inf``) follow clingo.
* An action resolves to an operator, whose ``pre`` must hold with its
  parameters bound to the action's arguments (variables local to ``pre`` are
  existential) and whose skill arguments are part of the candidate; otherwise it
  resolves directly to a skill.
* L4 rules fire when their guard (and the operator's ``pre``) holds; a rule named
  by a task step fires only while that step is current in some active task.
* L5: a monitor is triggered when its trigger holds; a recovery rule fires only
  while its monitor is triggered; a monitor proposes its ``do`` action (or the
  action of its target rule, if that rule fires) at its priority (default 1000)
  unless a rule of its ``protect`` scope fires.
* L7: a task instance is active when ``when`` holds and ``done`` does not; its
  current step is the first whose ``until`` does not hold; a ``do`` step proposes
  its action at the task's priority.
* The winner is the first candidate by (priority desc, declaration order, step
  order inside a task, action in clingo's symbol order, skill arguments).
  ``done`` when nothing fires and every task whose ``when`` holds is done.

Values are plain Python: ``int``; ``str`` for a symbolic constant; :class:`Text`
for a string; ``(name, arg, ...)`` tuples for compound terms; :class:`NegTerm`
for clingo's ``-f(x)``; :data:`SUP`/:data:`INF`. ``clingo.Symbol`` is used
only to order values the way clingo does.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import clingo

from kintsugi import ir
from kintsugi.checker import Checked

__all__ = [
    "ReferenceInterpreter",
    "RefDecision",
    "RefModel",
    "OracleError",
    "Text",
    "NegTerm",
    "SUP",
    "INF",
    "format_value",
    "format_atom",
    "value_from_state",
]

IDENT_RE = re.compile(r"[a-z_][A-Za-z0-9_']*\Z")


class OracleError(RuntimeError):
    """The reference interpreter met a program it cannot evaluate (an unsafe clause)."""


# ------------------------------------------------------------------ values


class Text:
    """A string value (``"a b"``), kept apart from symbolic constants (plain ``str``)."""

    __slots__ = ("s",)

    def __init__(self, s: str):
        self.s = s

    def __eq__(self, other: object) -> bool:
        return type(other) is Text and other.s == self.s  # type: ignore[union-attr]

    def __hash__(self) -> int:
        return hash(("Text", self.s))

    def __repr__(self) -> str:
        return f"Text({self.s!r})"


class NegTerm:
    """clingo's classically negated symbol ``-f(x)`` / ``-a``."""

    __slots__ = ("v",)

    def __init__(self, v: Any):
        self.v = v

    def __eq__(self, other: object) -> bool:
        return type(other) is NegTerm and other.v == self.v  # type: ignore[union-attr]

    def __hash__(self) -> int:
        return hash(("NegTerm", self.v))

    def __repr__(self) -> str:
        return f"NegTerm({self.v!r})"


class _Extreme:
    __slots__ = ("name",)

    def __init__(self, name: str):
        self.name = name

    def __repr__(self) -> str:
        return self.name


SUP = _Extreme("#sup")
INF = _Extreme("#inf")


_STR_CACHE: dict[str, Any] = {}


def value_from_state(v: Any) -> Any:
    """A state value (int, str, [name, args...]) as a reference value (the engine's convention)."""
    if isinstance(v, bool):
        raise TypeError(f"booleans are not fact arguments: {v!r}")
    if isinstance(v, int):
        return v
    if isinstance(v, str):
        got = _STR_CACHE.get(v)
        if got is None:
            if len(_STR_CACHE) > 100_000:
                _STR_CACHE.clear()
            got = _STR_CACHE[v] = v if IDENT_RE.match(v) and not v.startswith("k_") else Text(v)
        return got
    if isinstance(v, (list, tuple)) and v and isinstance(v[0], str):
        if len(v) == 1:
            return v[0]
        return (v[0], *(value_from_state(x) for x in v[1:]))
    raise TypeError(f"unsupported fact argument {v!r}")


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def format_value(v: Any) -> str:
    """A value as clingo prints the corresponding symbol."""
    t = type(v)
    if t is int:
        return str(v)
    if t is str:
        return v
    if t is tuple:
        return f"{v[0]}({','.join(format_value(a) for a in v[1:])})"
    if t is Text:
        return _quote(v.s)
    if t is NegTerm:
        return "-" + format_value(v.v)
    if v is SUP or v is INF:
        return v.name
    raise TypeError(v)


def format_atom(pred: str, args: tuple, prev: bool = False) -> str:
    text = f"{pred}({','.join(format_value(a) for a in args)})" if args else pred
    return "prev " + text if prev else text


_SYM_CACHE: dict = {}


def _sym(v: Any) -> clingo.Symbol:
    """The clingo symbol of a value; used for ordering only."""
    try:
        return _SYM_CACHE[(type(v), v)]
    except KeyError:
        pass
    except TypeError:  # unhashable: never happens for reference values
        raise
    t = type(v)
    if t is int:
        s = clingo.Number(v)
    elif t is str:
        s = clingo.Function(v)
    elif t is tuple:
        s = clingo.Function(v[0], [_sym(a) for a in v[1:]])
    elif t is Text:
        s = clingo.String(v.s)
    elif t is NegTerm:
        inner = _sym(v.v)
        s = clingo.Function(inner.name, inner.arguments, not inner.positive)
    elif v is SUP:
        s = clingo.Supremum
    elif v is INF:
        s = clingo.Infimum
    else:
        raise TypeError(v)
    if len(_SYM_CACHE) > 200_000:
        _SYM_CACHE.clear()
    _SYM_CACHE[(t, v)] = s
    return s


def _less(a: Any, b: Any) -> bool:
    if type(a) is int and type(b) is int:
        return a < b
    return _sym(a) < _sym(b)


def _compare(op: str, a: Any, b: Any) -> bool:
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


def _neg(v: Any) -> Any:
    t = type(v)
    if t is int:
        return -v
    if t is str or t is tuple:
        return NegTerm(v)
    if t is NegTerm:
        return v.v
    return None


def _arith(op: str, x: Any, y: Any) -> Any:
    if type(x) is not int or type(y) is not int:
        return None
    if op == "+":
        return x + y
    if op == "-":
        return x - y
    if op == "*":
        return x * y
    if y == 0:
        return None
    q = abs(x) // abs(y)
    if (x < 0) != (y < 0):
        q = -q
    return q if op == "/" else x - q * y


# ------------------------------------------------------------------ terms

Env = dict
Fn = Callable[[Env], Any]


def _vars_of(t: ir.Term) -> set[str]:
    return {v.name for v in ir.term_vars(t)}


def _has_arith(t: ir.Term) -> bool:
    if isinstance(t, (ir.BinOp, ir.Neg)):
        return True
    if isinstance(t, ir.Func):
        return any(_has_arith(a) for a in t.args)
    return False


def _const_value(t: ir.Term) -> Any:
    if isinstance(t, ir.Int):
        return t.value
    if isinstance(t, ir.Const):
        return t.name
    if isinstance(t, ir.Str):
        return Text(t.value)
    raise TypeError(t)


def compile_term(t: ir.Term) -> Fn:
    """A function env -> value (None when unbound or undefined)."""
    if isinstance(t, ir.Var):
        if t.anonymous:
            raise OracleError("`_` cannot be evaluated")
        n = t.name
        return lambda env: env.get(n)
    if isinstance(t, (ir.Int, ir.Const, ir.Str)):
        v = _const_value(t)
        return lambda env: v
    if isinstance(t, ir.Func):
        name = t.name
        fns = [compile_term(a) for a in t.args]
        if not _vars_of(t) and not _has_anon_var(t):
            folded = tuple(f({}) for f in fns)
            if None not in folded:
                val = (name, *folded)
                return lambda env: val

        def func(env: Env) -> Any:
            vals = []
            for f in fns:
                x = f(env)
                if x is None:
                    return None
                vals.append(x)
            return (name, *vals)

        return func
    if isinstance(t, ir.BinOp):
        op, lf, rf = t.op, compile_term(t.left), compile_term(t.right)

        def binop(env: Env) -> Any:
            a = lf(env)
            if a is None:
                return None
            b = rf(env)
            if b is None:
                return None
            return _arith(op, a, b)

        return binop
    if isinstance(t, ir.Neg):
        inner = compile_term(t.term)

        def neg(env: Env) -> Any:
            a = inner(env)
            return None if a is None else _neg(a)

        return neg
    raise OracleError(f"cannot evaluate {t.dsl()} here")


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
        return _const_value(t) == v
    if isinstance(t, ir.Func):
        if type(v) is not tuple or v[0] != t.name or len(v) != len(t.args) + 1:
            return False
        return all(_match(a, x, env) for a, x in zip(t.args, v[1:]))
    if isinstance(t, (ir.BinOp, ir.Neg)):
        free = [n for n in _vars_of(t) if n not in env]
        if not free:
            got = compile_term(t)(env)
            return got is not None and got == v
        return _invert(t, v, env)
    return False


def _invert(t: ir.Term, v: Any, env: Env) -> bool:
    """Solve ``t = v`` for the one unbound variable of a linear term (as clingo's grounder does)."""
    if isinstance(t, ir.Var):
        return _match(t, v, env)
    if isinstance(t, ir.Neg):
        w = _neg(v)
        return w is not None and _invert(t.term, w, env)
    if isinstance(t, ir.BinOp):
        lfree = any(n not in env for n in _vars_of(t.left))
        rfree = any(n not in env for n in _vars_of(t.right))
        if lfree == rfree or type(v) is not int:
            return False
        known = compile_term(t.right if lfree else t.left)(env)
        unknown = t.left if lfree else t.right
        if type(known) is not int:
            return False
        if t.op == "+":
            return _invert(unknown, v - known, env)
        if t.op == "-":
            return _invert(unknown, v + known if lfree else known - v, env)
        if t.op == "*":
            if known == 0 or v % known:
                return False
            return _invert(unknown, v // known, env)
        return False
    return False


# ------------------------------------------------------------------ plans

POS, NEG, CMP, ASSIGN, AGG, NEGX = range(6)


@dataclass
class _AggSpec:
    fn: str
    terms: list[Fn]
    plan: "_Plan"
    globals: tuple[str, ...]


@dataclass
class _Plan:
    steps: list[tuple]
    preds: set[str]  # predicate keys read (including inside aggregates)
    positives: list[tuple[str, tuple[ir.Term, ...], bool]]  # for proofs: (pred, args, prev)


def _pkey(a: ir.Atom, prev: bool) -> str:
    return ("prev:" + a.pred) if prev else a.pred


def _lit_outside_vars(l: ir.Literal) -> set[str]:
    """Variables of a literal that occur outside aggregates."""
    if isinstance(l, ir.AtomLit):
        return {v.name for v in ir.term_vars_many(l.atom.args)}
    if isinstance(l, ir.Cmp):
        out: set[str] = set()
        for side in (l.left, l.right):
            if not isinstance(side, ir.Aggregate):
                out |= _vars_of(side)
        return out
    return set()


def _agg_vars(agg: ir.Aggregate) -> set[str]:
    out = {v.name for v in ir.term_vars_many(agg.terms)}
    for l in agg.body:
        out |= _lit_outside_vars(l)
        if isinstance(l, ir.Cmp):
            for side in (l.left, l.right):
                if isinstance(side, ir.Aggregate):
                    out |= _agg_vars(side)
    return out


def build_plan(body: Iterable[ir.Literal], bound: Iterable[str] = (), outside: Iterable[str] = ()) -> _Plan:
    """Order a body for evaluation: positive literals (most bound first) interleaved with
    every negation, comparison, assignment and aggregate as soon as its variables are bound.

    ``outside`` are variables used beyond the body (a head, an action): they make the
    variables of aggregates global."""
    body = [l for l in body if not isinstance(l, ir.TrueLit)]
    bound = set(bound)
    everywhere = set(outside)
    for l in body:
        everywhere |= _lit_outside_vars(l)
    positives = [l for l in body if isinstance(l, ir.AtomLit) and not l.negated]
    others = [l for l in body if not (isinstance(l, ir.AtomLit) and not l.negated)]
    steps: list[tuple] = []
    preds: set[str] = set()
    for l in body:
        if isinstance(l, ir.AtomLit):
            preds.add(_pkey(l.atom, l.prev))

    def ready(l: ir.Literal) -> tuple | None:
        if isinstance(l, ir.AtomLit):  # negative
            if _lit_outside_vars(l) <= bound:
                if any(_has_anon_var(a) for a in l.atom.args):  # `not p(X, _)`: no p(X, anything)
                    return (NEGX,) + _match_spec(l, bound)
                return (NEG, _pkey(l.atom, l.prev), tuple(compile_term(a) for a in l.atom.args))
            return None
        assert isinstance(l, ir.Cmp)
        aggs = [s for s in (l.left, l.right) if isinstance(s, ir.Aggregate)]
        if aggs:
            agg = aggs[0]
            other = l.right if agg is l.left else l.left
            glob = tuple(sorted(_agg_vars(agg) & everywhere))
            if not set(glob) <= bound:
                return None
            if isinstance(other, ir.Aggregate):
                raise OracleError("a comparison of two aggregates")
            assign = None
            if l.op == "=" and isinstance(other, ir.Var) and not other.anonymous and other.name not in bound:
                assign = other.name
            elif not _vars_of(other) <= bound:
                return None
            inner = build_plan(agg.body, glob, agg_terms_outside(agg))
            preds.update(inner.preds)
            spec = _AggSpec(agg.fn, [compile_term(t) for t in agg.terms], inner, glob)
            other_fn = None if assign else compile_term(other)
            return (AGG, spec, l.op, other_fn, agg is l.left, assign)
        if l.op == "=":
            for var, expr in ((l.left, l.right), (l.right, l.left)):
                if isinstance(var, ir.Var) and not var.anonymous and var.name not in bound and _vars_of(expr) <= bound:
                    if isinstance(expr, ir.Var) and expr.anonymous:
                        continue
                    return (ASSIGN, var.name, compile_term(expr))
        if _vars_of(l.left) <= bound and _vars_of(l.right) <= bound:
            return (CMP, l.op, compile_term(l.left), compile_term(l.right))
        return None

    def flush() -> None:
        progress = True
        while progress:
            progress = False
            for l in list(others):
                step = ready(l)
                if step is not None:
                    others.remove(l)
                    steps.append(step)
                    if step[0] == ASSIGN:
                        bound.add(step[1])
                    elif step[0] == AGG and step[5] is not None:
                        bound.add(step[5])
                    progress = True

    flush()
    while positives:
        best = None
        for l in positives:
            args = l.atom.args
            blocked = any(_has_arith(a) and not _vars_of(a) <= bound for a in args)
            nbound = sum(1 for a in args if _vars_of(a) <= bound and not (isinstance(a, ir.Var) and a.anonymous))
            score = (not blocked, nbound > 0)
            if best is None or score > best[0]:
                best = (score, l)
        lit = best[1]  # type: ignore[index]
        positives.remove(lit)
        steps.append(_pos_step(lit, bound))
        bound |= _lit_outside_vars(lit)
        flush()
    if others:
        raise OracleError("unsafe body: " + ", ".join(l.dsl() for l in others))
    pos_info = [(l.atom.pred, l.atom.args, l.prev) for l in body if isinstance(l, ir.AtomLit) and not l.negated]
    return _Plan(steps, preds, pos_info)


def agg_terms_outside(agg: ir.Aggregate) -> set[str]:
    return {v.name for v in ir.term_vars_many(agg.terms)}


def _match_spec(l: ir.AtomLit, bound: set[str]) -> tuple:
    """(pred key, index positions, their value functions, the other positions to match)."""
    keypos, keyfns, rest = [], [], []
    for i, a in enumerate(l.atom.args):
        if isinstance(a, ir.Var) and a.anonymous:
            continue
        if _vars_of(a) <= bound and not _has_anon_var(a):
            keypos.append(i)
            keyfns.append(compile_term(a))
        elif isinstance(a, ir.Var):
            rest.append((i, a.name, None))  # bind (or check a repeated variable)
        else:
            rest.append((i, None, a))  # structural / inverse match
    return (_pkey(l.atom, l.prev), tuple(keypos), tuple(keyfns), tuple(rest))


def _pos_step(l: ir.AtomLit, bound: set[str]) -> tuple:
    return (POS,) + _match_spec(l, bound)


def _has_anon_var(t: ir.Term) -> bool:
    if isinstance(t, ir.Var):
        return t.anonymous
    if isinstance(t, ir.Func):
        return any(_has_anon_var(a) for a in t.args)
    if isinstance(t, ir.BinOp):
        return _has_anon_var(t.left) or _has_anon_var(t.right)
    if isinstance(t, ir.Neg):
        return _has_anon_var(t.term)
    return False


# ------------------------------------------------------------------ model


class RefModel:
    """The true atoms of one state: facts, previous-step fields and derived relations.

    ``rel[pred][args] = level`` (0 for state facts; for a derived atom the fixpoint
    round that first derived it, so every atom has a support of lower level)."""

    def __init__(self) -> None:
        self.rel: dict[str, dict[tuple, int]] = {}
        self._idx: dict[str, list[tuple[tuple[int, ...], dict]]] = {}
        #: L7/L5 view: task -> {args: (done, current step or None, set of done steps)}
        self.tasks: dict[str, dict[tuple, tuple[bool, str | None, frozenset]]] = {}
        self.triggered: set[str] = set()
        self.suppressed: set[str] = set()

    def tuples(self, pkey: str) -> dict[tuple, int]:
        return self.rel.get(pkey) or {}

    def add(self, pkey: str, tup: tuple, level: int) -> bool:
        rel = self.rel.setdefault(pkey, {})
        if tup in rel:
            return False
        rel[tup] = level
        for positions, index in self._idx.get(pkey, ()):
            index.setdefault(tuple(tup[i] for i in positions), []).append(tup)
        return True

    def index(self, pkey: str, positions: tuple[int, ...]) -> dict:
        for pos, index in self._idx.get(pkey, ()):
            if pos == positions:
                return index
        index: dict = {}
        for tup in self.tuples(pkey):
            index.setdefault(tuple(tup[i] for i in positions), []).append(tup)
        self._idx.setdefault(pkey, []).append((positions, index))
        return index

    def holds(self, pred: str, args: tuple = (), prev: bool = False) -> bool:
        return tuple(args) in self.tuples(("prev:" + pred) if prev else pred)

    def atom_strings(self) -> set[str]:
        """Every true atom as clingo prints it (``prev p(a)`` for previous-step facts)."""
        out = set()
        for pkey, tups in self.rel.items():
            prev = pkey.startswith("prev:")
            pred = pkey[5:] if prev else pkey
            for t in tups:
                out.add(format_atom(pred, t, prev))
        return out


# ------------------------------------------------------------------ decisions


@dataclass
class RefDecision:
    status: str  # "action" | "none" | "done"
    action: str | None
    rule_key: str | None
    fired: list[tuple[str, str, int]]
    atoms: set[str]
    priority: int | None = None
    model: RefModel | None = field(default=None, repr=False, compare=False)


@dataclass
class _Cand:
    key: str
    name: str
    kind: str  # rule | recovery | monitor | step
    priority: int
    order: int
    sub: int  # step position inside a task
    action: ir.Action | None = None  # None for a monitor that recovers with a rule
    plan: _Plan | None = None
    action_fns: tuple = ()
    skill_fns: tuple = ()
    body: tuple = ()
    gates: tuple = ()  # (task, step) pairs for gated rules
    monitor: str | None = None  # recovery: its monitor; monitor: itself
    target: str | None = None  # monitor recovering with a rule
    task: str | None = None
    step: str | None = None


def _candidates(rel: dict, index: dict | None, keyfns: tuple, env: Env):
    if index is None:
        return rel
    key = []
    for f in keyfns:
        v = f(env)
        if v is None:
            return ()
        key.append(v)
    return index.get(tuple(key), ())


def _match_rest(rest: tuple, tup: tuple, env: Env) -> Env | None:
    e2 = dict(env)
    for i, var, term in rest:
        if var is not None:
            have = e2.get(var)
            if have is None:
                e2[var] = tup[i]
            elif have != tup[i]:
                return None
        elif not _match(term, tup[i], e2):
            return None
    return e2


class _Run:
    """One decision: lazily evaluated strata and candidates over one state."""

    def __init__(self, ref: "ReferenceInterpreter", model: RefModel):
        self.ref = ref
        self.m = model
        self.round = 0
        self.done_sccs: set[int] = set()
        self.agg_cache: dict = {}
        self.inst: dict[str, list] = {}
        self.trig: dict[str, bool] = {}
        self.supp: dict[str, bool] = {}
        self.task_info: dict[str, dict] = {}

    # ---------------------------------------------------- relations
    def ensure(self, preds: Iterable[str]) -> None:
        ref = self.ref
        todo = []
        stack = [ref.scc_of[p] for p in preds if p in ref.scc_of]
        seen = set()
        while stack:
            s = stack.pop()
            if s in seen or s in self.done_sccs:
                continue
            seen.add(s)
            todo.append(s)
            stack.extend(ref.scc_deps[s])
        for s in sorted(todo):  # SCC numbers are a topological order (dependencies first)
            self.fixpoint(s)

    def fixpoint(self, s: int) -> None:
        ref, m = self.ref, self.m
        clauses = ref.scc_clauses[s]
        recursive = ref.scc_recursive[s]
        while True:
            self.round += 1
            new = []
            for head_fns, head_pred, plan in clauses:
                for env in self.solve(plan, {}):
                    tup = []
                    for f in head_fns:
                        v = f(env)
                        if v is None:
                            break
                        tup.append(v)
                    else:
                        tup = tuple(tup)
                        if tup not in m.tuples(head_pred):
                            new.append((head_pred, tup))
            added = False
            for pred, tup in new:
                added |= m.add(pred, tup, self.round)
            if not added or not recursive:
                break
        self.done_sccs.add(s)

    # ---------------------------------------------------- joins
    def solve(self, plan: _Plan, env: Env, max_level: int | None = None) -> list[Env]:
        m = self.m
        frontier = [env]
        for step in plan.steps:
            kind = step[0]
            nxt: list[Env] = []
            if kind == POS:
                _, pkey, keypos, keyfns, rest = step
                rel = m.tuples(pkey)
                if not rel:
                    return []
                index = m.index(pkey, keypos) if keypos else None
                for e in frontier:
                    for tup in _candidates(rel, index, keyfns, e):
                        if max_level is not None and rel[tup] > max_level:
                            continue
                        if not rest:
                            nxt.append(e)
                            continue
                        e2 = _match_rest(rest, tup, e)
                        if e2 is not None:
                            nxt.append(e2)
            elif kind == NEGX:
                _, pkey, keypos, keyfns, rest = step
                rel = m.tuples(pkey)
                index = m.index(pkey, keypos) if keypos and rel else None
                for e in frontier:
                    if not rel or not any(_match_rest(rest, tup, e) is not None for tup in _candidates(rel, index, keyfns, e)):
                        nxt.append(e)
            elif kind == NEG:
                _, pkey, fns = step
                rel = m.tuples(pkey)
                for e in frontier:
                    tup = []
                    for f in fns:
                        v = f(e)
                        if v is None:
                            break
                        tup.append(v)
                    else:
                        if tuple(tup) not in rel:
                            nxt.append(e)
            elif kind == CMP:
                _, op, lf, rf = step
                for e in frontier:
                    a = lf(e)
                    if a is None:
                        continue
                    b = rf(e)
                    if b is not None and _compare(op, a, b):
                        nxt.append(e)
            elif kind == ASSIGN:
                _, var, f = step
                for e in frontier:
                    v = f(e)
                    if v is not None:
                        e2 = dict(e)
                        e2[var] = v
                        nxt.append(e2)
            else:  # AGG
                _, spec, op, other_fn, agg_left, assign = step
                for e in frontier:
                    val = self.aggregate(spec, e)
                    if assign is not None:
                        e2 = dict(e)
                        e2[assign] = val
                        nxt.append(e2)
                        continue
                    other = other_fn(e)
                    if other is None:
                        continue
                    if _compare(op, val, other) if agg_left else _compare(op, other, val):
                        nxt.append(e)
            frontier = nxt
            if not frontier:
                return []
        return frontier

    def aggregate(self, spec: _AggSpec, env: Env) -> Any:
        key = (id(spec), tuple(env.get(g) for g in spec.globals))
        hit = self.agg_cache.get(key)
        if hit is not None:
            return hit
        seed = {g: env[g] for g in spec.globals}
        elems = set()
        for e in self.solve(spec.plan, seed):
            t = []
            for f in spec.terms:
                v = f(e)
                if v is None:
                    break
                t.append(v)
            else:
                elems.add(tuple(t))
        if spec.fn == "count":
            val: Any = len(elems)
        elif spec.fn == "sum":
            val = sum(t[0] for t in elems if type(t[0]) is int)
        elif not elems:
            val = SUP if spec.fn == "min" else INF
        else:
            firsts = [t[0] for t in elems]
            if all(type(x) is int for x in firsts):
                val = min(firsts) if spec.fn == "min" else max(firsts)
            else:
                best = firsts[0]
                for x in firsts[1:]:
                    if (_less(x, best) if spec.fn == "min" else _less(best, x)):
                        best = x
                val = best
        self.agg_cache[key] = val
        return val

    # ---------------------------------------------------- L5 / L7
    def triggered(self, monitor: str) -> bool:
        got = self.trig.get(monitor)
        if got is None:
            plan = self.ref.trigger_plans[monitor]
            self.ensure(plan.preds)
            got = bool(self.solve(plan, {}))
            self.trig[monitor] = got
            if got:
                self.m.triggered.add(monitor)
        return got

    def suppressed(self, monitor: str) -> bool:
        got = self.supp.get(monitor)
        if got is None:
            got = any(self.instances(self.ref.cand_by_name[n]) for n in self.ref.checked.monitors[monitor].protect if n in self.ref.cand_by_name)
            self.supp[monitor] = got
            if got:
                self.m.suppressed.add(monitor)
        return got

    def task(self, name: str) -> dict:
        info = self.task_info.get(name)
        if info is not None:
            return info
        ref = self.ref
        t = ref.checked.tasks[name]
        when_plan, done_plan, until_plans = ref.task_plans[name]
        self.ensure(when_plan.preds)
        params = [p.var for p in t.params]
        insts = {}
        for env in self.solve(when_plan, {}):
            insts.setdefault(tuple(env[p] for p in params), None)
        info = {}
        for args in insts:
            env0 = dict(zip(params, args))
            self.ensure(done_plan.preds)
            done = bool(self.solve(done_plan, dict(env0)))
            sdone = set()
            for s, plan in zip(t.steps, until_plans):
                if plan is not None:
                    self.ensure(plan.preds)
                    if self.solve(plan, dict(env0)):
                        sdone.add(s.name)
            current = None
            if not done:
                for s in t.steps:
                    if s.name not in sdone:
                        current = s.name
                        break
            info[args] = (done, current, frozenset(sdone))
        self.task_info[name] = info
        self.m.tasks[name] = info
        return info

    def step_on(self, task: str, step: str) -> bool:
        return any(cur == step for _d, cur, _s in self.task(task).values())

    # ---------------------------------------------------- candidates
    def instances(self, c: _Cand) -> list[tuple[Any, tuple, Env]]:
        """Distinct (action value, skill argument values, witness env) proposed by a candidate."""
        got = self.inst.get(id(c))
        if got is not None:
            return got
        out: list = []
        if c.kind == "rule":
            if not c.gates or any(self.step_on(t, s) for t, s in c.gates):
                out = self._solutions(c, [{}])
        elif c.kind == "recovery":
            if self.triggered(c.monitor):  # type: ignore[arg-type]
                out = self._solutions(c, [{}])
        elif c.kind == "monitor":
            if self.triggered(c.name) and not self.suppressed(c.name):
                if c.target is not None:
                    out = list(self.instances(self.ref.cand_by_name[c.target]))
                else:
                    out = self._solutions(c, [{}])
        else:  # step
            info = self.task(c.task)  # type: ignore[arg-type]
            params = [p.var for p in self.ref.checked.tasks[c.task].params]  # type: ignore[index]
            seeds = [dict(zip(params, args)) for args, (_d, cur, _s) in info.items() if cur == c.step]
            if seeds:
                out = self._solutions(c, seeds)
        self.inst[id(c)] = out
        return out

    def _solutions(self, c: _Cand, seeds: list[Env]) -> list:
        plan = c.plan
        assert plan is not None
        self.ensure(plan.preds)
        seen = {}
        for seed in seeds:
            for env in self.solve(plan, seed):
                vals = []
                for f in c.action_fns:
                    v = f(env)
                    if v is None:
                        break
                    vals.append(v)
                else:
                    skill = []
                    for f in c.skill_fns:
                        v = f(env)
                        if v is None:
                            break
                        skill.append(v)
                    else:
                        action = (c.action.name, *vals) if vals else c.action.name  # type: ignore[union-attr]
                        k = (action, tuple(skill))
                        if k not in seen:
                            seen[k] = env
        return [(a, s, env) for (a, s), env in seen.items()]

    # ---------------------------------------------------- proofs
    def prove_plan(self, plan: _Plan, env: Env, out: set[str], max_level: int | None = None) -> None:
        for pred, args, prev in plan.positives:
            pkey = ("prev:" + pred) if prev else pred
            rel = self.m.tuples(pkey)
            if all(not _has_anon_var(a) for a in args):
                tup = tuple(compile_term(a)(env) for a in args)
            else:
                tup = next(
                    t for t in rel
                    if (max_level is None or rel[t] <= max_level)
                    and all(_match(a, v, dict(env)) for a, v in zip(args, t))
                )
            self.prove_atom(pred, tup, prev, out)

    def prove_atom(self, pred: str, tup: tuple, prev: bool, out: set[str]) -> None:
        text = format_atom(pred, tup, prev)
        if text in out:
            return
        out.add(text)
        ref = self.ref
        if prev or pred not in ref.clauses_of:
            return
        level = self.m.tuples(pred).get(tup)
        if level is None:
            raise OracleError(f"{text} is not in the model")
        for head, plan_for in ref.clauses_of[pred]:
            env: Env = {}
            ok = True
            bound = []
            for a, v in zip(head.args, tup):
                if isinstance(a, ir.Var) and not a.anonymous or isinstance(a, (ir.Int, ir.Const, ir.Str)):
                    if not _match(a, v, env):
                        ok = False
                        break
                    if isinstance(a, ir.Var):
                        bound.append(a.name)
            if not ok:
                continue
            plan = plan_for(frozenset(bound))
            head_fns = [compile_term(a) for a in head.args]
            for sol in self.solve(plan, env, max_level=level - 1):
                if tuple(f(sol) for f in head_fns) == tup:
                    self.prove_plan(plan, sol, out, level - 1)
                    return
        raise OracleError(f"no well-founded support for {text}")

    def prove_candidate(self, c: _Cand, env: Env, out: set[str]) -> None:
        ref = self.ref
        if c.kind == "monitor":
            self.prove_trigger(c.name, out)
            if c.target is not None:
                target = ref.cand_by_name[c.target]
                self.prove_candidate(target, env, out)
                return
        if c.kind == "recovery":
            self.prove_trigger(c.monitor, out)  # type: ignore[arg-type]
        if c.kind == "rule" and c.gates:
            for t, s in c.gates:
                if self.step_on(t, s):
                    self.prove_step(t, s, None, out)
                    break
        if c.kind == "step":
            params = [p.var for p in ref.checked.tasks[c.task].params]  # type: ignore[index]
            self.prove_step(c.task, c.step, tuple(env[p] for p in params), out)  # type: ignore[arg-type]
        if c.plan is not None:
            self.prove_plan(c.plan, env, out)

    def prove_trigger(self, monitor: str, out: set[str]) -> None:
        plan = self.ref.trigger_plans[monitor]
        sols = self.solve(plan, {})
        if sols:
            self.prove_plan(plan, sols[0], out)

    def prove_step(self, task: str, step: str, args: tuple | None, out: set[str]) -> None:
        t = self.ref.checked.tasks[task]
        params = [p.var for p in t.params]
        when_plan, _done, until_plans = self.ref.task_plans[task]
        for inst, (_d, cur, _s) in self.task(task).items():
            if cur != step or (args is not None and inst != args):
                continue
            env0 = dict(zip(params, inst))
            sols = self.solve(when_plan, dict(env0))
            if sols:
                self.prove_plan(when_plan, sols[0], out)
            for s, plan in zip(t.steps, until_plans):
                if s.name == step:
                    break
                if plan is not None:
                    sols = self.solve(plan, dict(env0))
                    if sols:
                        self.prove_plan(plan, sols[0], out)
            return


class ReferenceInterpreter:
    """A first-match interpreter of a checked KB, in plain Python."""

    def __init__(self, checked: Checked):
        self.checked = checked
        kb = checked.kb
        self.thr = {("const", n): ir.Int(v) for n, v in checked.thresholds.items()}
        self.order = {}
        for i, e in enumerate(kb.entries):
            self.order.setdefault(e.key, i)
        self._build_relations()
        self._build_candidates()

    # -------------------------------------------------------- setup
    def _sub_body(self, body) -> tuple:
        return tuple(l for l in ir.substitute_body(tuple(body), self.thr) if not isinstance(l, ir.TrueLit))

    def _build_relations(self) -> None:
        clauses: dict[str, list[ir.Clause]] = {}
        for e in self.checked.kb.entries:
            if isinstance(e, ir.Relation):
                for c in e.clauses:
                    head = ir.substitute_atom(c.head, self.thr)
                    clauses.setdefault(e.name, []).append(ir.Clause(head, self._sub_body(c.body), c.span))
        self.relation_clauses = clauses
        # dependency graph among defined predicates
        deps: dict[str, set[str]] = {}
        for p, cls in clauses.items():
            d = deps.setdefault(p, set())
            for c in cls:
                d |= {q for q in _body_preds(c.body) if q in clauses}
        sccs = _tarjan(sorted(clauses), deps)
        self.scc_of: dict[str, int] = {}
        for i, comp in enumerate(sccs):
            for p in comp:
                self.scc_of[p] = i
        self.scc_deps: list[set[int]] = []
        self.scc_clauses: list[list] = []
        self.scc_recursive: list[bool] = []
        for i, comp in enumerate(sccs):
            d = {self.scc_of[q] for p in comp for q in deps[p]}
            self.scc_recursive.append(i in d)
            d.discard(i)
            self.scc_deps.append(d)
            cl = []
            for p in comp:
                for c in clauses[p]:
                    outside = {v.name for v in ir.term_vars_many(c.head.args)}
                    cl.append((tuple(compile_term(a) for a in c.head.args), p, build_plan(c.body, (), outside)))
            self.scc_clauses.append(cl)
        # clause lookup for proofs: plans seeded with the head's plain variables
        self.clauses_of: dict[str, list] = {}
        for p, cls in clauses.items():
            for c in cls:
                outside = frozenset(v.name for v in ir.term_vars_many(c.head.args))
                cache: dict = {}

                def plan_for(bound: frozenset, _c=c, _o=outside, _cache=cache) -> _Plan:
                    got = _cache.get(bound)
                    if got is None:
                        got = _cache[bound] = build_plan(_c.body, bound, _o)
                    return got

                self.clauses_of.setdefault(p, []).append((c.head, plan_for))

    def _inline(self, action: ir.Action, guard: tuple, seed_vars: Iterable[str] = ()) -> tuple:
        """Guard + operator precondition (params bound to the action's arguments, locals renamed)."""
        args = tuple(ir.substitute(a, self.thr) for a in action.args)
        guard = self._sub_body(guard)
        op = self.checked.operators.get(action.name)
        if op is None:
            return guard, args, args
        used = set(seed_vars)
        for l in guard:
            used |= _lit_all_vars(l)
        for a in args:
            used |= _vars_of(a)
        sub: dict = dict(self.thr)
        for p, a in zip(op.params, args):
            sub[p.var] = a
        local = set()
        for l in op.pre:
            local |= _lit_all_vars(l)
        for a in op.skill_args:
            local |= _vars_of(a)
        local -= {p.var for p in op.params}
        for v in sorted(local):
            fresh = f"{v}_op{len(used)}"
            while fresh in used:
                fresh += "_"
            used.add(fresh)
            sub[v] = ir.Var(fresh)
        pre = tuple(l for l in ir.substitute_body(op.pre, sub) if not isinstance(l, ir.TrueLit))
        skill_args = tuple(ir.substitute(a, sub) for a in op.skill_args)
        return guard + pre, args, skill_args

    def _cand(self, entry, name, kind, priority, action, guard, sub=0, seed_vars=(), **kw) -> _Cand:
        body, args, skill_args = self._inline(action, guard, seed_vars)
        outside = set(seed_vars)
        for a in args + skill_args:
            outside |= _vars_of(a)
        plan = build_plan(body, seed_vars, outside)
        return _Cand(
            entry.key, name, kind, priority, self.order[entry.key], sub, action, plan,
            tuple(compile_term(a) for a in args), tuple(compile_term(a) for a in skill_args), body, **kw,
        )

    def _build_candidates(self) -> None:
        c = self.checked
        cands: list[_Cand] = []
        self.cand_by_name: dict[str, _Cand] = {}
        for r in c.rules.values():
            cand = self._cand(r, r.name, "rule", r.priority, r.action, r.guard, gates=tuple(c.gated.get(r.name, ())))
            cands.append(cand)
            self.cand_by_name[r.name] = cand
        for rec in c.recoveries.values():
            cand = self._cand(rec, rec.name, "recovery", rec.priority, rec.action, rec.guard, monitor=rec.monitor)
            cands.append(cand)
            self.cand_by_name[rec.name] = cand
        self.trigger_plans: dict[str, _Plan] = {}
        for m in c.monitors.values():
            self.trigger_plans[m.name] = build_plan(self._sub_body(m.trigger))
            if m.recover_action is not None:
                cand = self._cand(m, m.name, "monitor", m.effective_priority, m.recover_action, m.trigger, monitor=m.name)
            else:
                cand = _Cand(m.key, m.name, "monitor", m.effective_priority, self.order[m.key], 0, monitor=m.name, target=m.recover_rule)
            cands.append(cand)
        self.task_plans: dict[str, tuple] = {}
        for t in c.tasks.values():
            params = [p.var for p in t.params]
            when = build_plan(self._sub_body(t.when), (), params)
            done = build_plan(self._sub_body(t.done), params)
            untils = [build_plan(self._sub_body(s.until), params) if s.until else None for s in t.steps]
            self.task_plans[t.name] = (when, done, untils)
            for k, s in enumerate(t.steps):
                if s.action is not None:
                    cands.append(
                        self._cand(t, f"{t.name}.{s.name}", "step", t.effective_priority, s.action, (), sub=k,
                                   seed_vars=params, task=t.name, step=s.name)
                    )
        self.candidates = sorted(cands, key=lambda x: (-x.priority, x.order, x.sub))
        self.raw_preds = {n for n, s in c.signatures.items() if s.kind == "raw"}

    # -------------------------------------------------------- deciding
    def model_of(self, state) -> RefModel:
        m = RefModel()
        for f in state.facts:
            m.add(f[0], tuple(value_from_state(v) for v in f[1:]), 0)
        for f in state.prev:
            m.add("prev:" + f[0], tuple(value_from_state(v) for v in f[1:]), 0)
        return m

    def decide(self, state, *, full: bool = True, proof: bool = True) -> RefDecision:
        """Decide one state. ``full`` evaluates every candidate (and the whole model) so
        ``fired`` lists them all; ``full=False`` stops at the first candidate that fires
        (the first-match baseline): ``fired`` then holds the winner's instances only."""
        model = self.model_of(state)
        run = _Run(self, model)
        fired: list[tuple] = []
        for c in self.candidates:
            inst = run.instances(c)
            if inst:
                for action, skill, env in inst:
                    fired.append((c, action, skill, env))
                if not full:
                    break
        if full:
            run.ensure(list(self.scc_of))
            for t in self.checked.tasks:
                run.task(t)
            for mname in self.checked.monitors:
                if run.triggered(mname):
                    run.suppressed(mname)
        fired.sort(key=lambda x: (-x[0].priority, x[0].order, x[0].sub, _sym(x[1]), _skill_sym(x[2])))
        fired_view = [(c.key, format_value(a), c.priority) for c, a, _s, _e in fired]
        if not fired:
            any_task = False
            all_done = True
            for t in self.checked.tasks:
                for done, _cur, _s in run.task(t).values():
                    any_task = True
                    all_done &= done
            status = "done" if any_task and all_done else "none"
            return RefDecision(status, None, None, fired_view, set(), None, model)
        c, action, _skill, env = fired[0]
        atoms: set[str] = set()
        if proof:
            run.prove_candidate(c, env, atoms)
        return RefDecision("action", format_value(action), c.key, fired_view, atoms, c.priority, model)


_NONE = clingo.Function("k_none")


def _skill_sym(vals: tuple) -> clingo.Symbol:
    """The order of skill arguments among a candidate's instances with the same action."""
    if not vals:
        return _NONE
    try:
        return _SYM_CACHE[("k_args", vals)]
    except KeyError:
        s = _SYM_CACHE[("k_args", vals)] = clingo.Function("k_args", [_sym(v) for v in vals])
        return s


def _lit_all_vars(l: ir.Literal) -> set[str]:
    out = _lit_outside_vars(l)
    if isinstance(l, ir.Cmp):
        for side in (l.left, l.right):
            if isinstance(side, ir.Aggregate):
                out |= _agg_vars(side)
    return out


def _body_preds(body) -> set[str]:
    out = set()
    for l in body:
        if isinstance(l, ir.AtomLit) and not l.prev:
            out.add(l.atom.pred)
        elif isinstance(l, ir.Cmp):
            for side in (l.left, l.right):
                if isinstance(side, ir.Aggregate):
                    out |= _body_preds(side.body)
    return out


def _tarjan(nodes: list[str], edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components, each emitted after every component it depends on."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(sorted(edges.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            node, it = work[-1]
            pushed = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                    pushed = True
                    break
                if w in on:
                    low[node] = min(low[node], index[w])
            if pushed:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == node:
                        break
                out.append(sorted(comp))
    return out
