"""Clause bodies of the fast path compiled to Python functions.

``compile_clause(clause) -> fn(ev) -> {head tuple, ...}`` writes one function per
compiled clause: the body's positive atoms become nested loops over the relations
(``ev.rel(key)``, indexed on the arguments bound at that point; an atom with every argument
bound is a membership test, not a loop), variables are Python locals, every other literal is
a test that skips to the next binding. A clause nesting more than ``MAX_NESTING`` blocks
(CPython compiles at most 20) raises :class:`NoCode`. The literal order
is the one :class:`kintsugi.fastpath.Plan` chose, and the values and the arithmetic are
the same (``_arith``, ``_cmp``), so the function yields exactly the plan's head tuples.
Clauses with literals it does not write (aggregates, negation with ``_``, patterns
solved through arithmetic) raise :class:`NoCode` and keep the interpreted plan.
"""

from __future__ import annotations

from typing import Any

from . import ir
from .fastplan import INT_MAX, INT_MIN, Plan, _agg_vars


class NoCode(Exception):
    pass


#: the deepest indentation written (the function body is 1, each loop one more): CPython
#: refuses more than 20 nested blocks, so a clause deeper than this keeps the interpreted plan
MAX_NESTING = 18

#: first element of the key of a relation's delta (the tuples new in the last fixpoint round)
DELTA = "\u0394"


def _var(name: str) -> str:
    return "v_" + name


class _Writer:
    def __init__(self, helpers: dict[str, Any]) -> None:
        self.lines: list[str] = []
        self.depth = 1
        self.max_depth = 1
        self.consts: list[Any] = []
        self.h = helpers
        self.n = 0
        #: per-call caches of a relation's tuples or index, set on first reach (``name = None`` up front)
        self.cached: list[str] = []
        #: ``a op b`` -> the temporary already holding it on every path to the current line
        #: (the body only nests deeper; an aggregate's own loops get a table of their own)
        self.cse: dict[str, str] = {}

    def emit(self, text: str) -> None:
        self.lines.append("    " * self.depth + text)
        self.max_depth = max(self.max_depth, self.depth)

    def tmp(self) -> str:
        self.n += 1
        return f"t{self.n}"

    def rel_part(self, key: tuple, what: str) -> str:
        """A local holding ``ev.rel(key).<what>``, fetched where the loop is first reached
        (a relation is computed only when a clause needs it) and reused for the rest of the
        call: the relations a clause reads do not change while it runs."""
        name = f"r{len(self.cached) + 1}"
        self.cached.append(name)
        # a relation already in this evaluation is read from its dict (what ev.rel does first;
        # a relation object is never false)
        rel = f"(rg({key!r}) or ev.rel({key!r}))"
        if what.startswith("index("):  # an index built already is read without calling Rel.index
            pos = what[len("index("):-1]
            self.emit(f"if {name} is None: {name} = ((_r := {rel})._idx or NOIDX).get({pos}) or _r.{what}")
        else:
            self.emit(f"if {name} is None: {name} = {rel}.{what}")
        return name

    def _atomic(self, code: str) -> str:
        """``code`` itself when it is a name or a constant, else a temporary holding its value."""
        if code.isidentifier() or (code.startswith("K[") and code[2:-1].isdigit()):
            return code
        t = self.tmp()
        self.emit(f"{t} = {code}")
        return t

    def values(self, parts: list[tuple[str, bool]]) -> str:
        """A tuple of the expressions ``parts``; with arithmetic that may give None, a
        temporary holding it and a ``continue`` when any part did."""
        tup = "(" + "".join(p[0] + ", " for p in parts) + ")"
        if not any(p[1] for p in parts):
            return tup
        t = self.tmp()
        self.emit(f"{t} = {tup}")
        self.emit(f"if None in {t}: continue")
        return t

    def const(self, v: Any) -> str:
        self.consts.append(v)
        return f"K[{len(self.consts) - 1}]"

    # expressions over bound variables; (code, may_be_none)
    def expr(self, t: ir.Term, bound: set[str]) -> tuple[str, bool]:
        if isinstance(t, ir.Var):
            if t.anonymous or t.name not in bound:
                raise NoCode("unbound variable in an expression")
            return _var(t.name), False
        if isinstance(t, (ir.Int, ir.Const, ir.Str)):
            return self.const(self.h["_const"](t)), False
        if isinstance(t, ir.Func):
            parts = [self.expr(a, bound) for a in t.args]
            code = "(" + ", ".join([repr(t.name)] + [p[0] for p in parts]) + ",)"
            if any(p[1] for p in parts):
                return f"_func({code})", True
            return code, False
        if isinstance(t, ir.BinOp):
            (a, _), (b, _) = self.expr(t.left, bound), self.expr(t.right, bound)
            if t.op not in ("+", "-", "*"):
                return f"_arith({t.op!r}, {a}, {b})", True
            # `+ - *` inline into a temporary (operands evaluated once, in the same order as
            # _arith's arguments): None unless both are integers, outside 32 bits unsupported
            a, b = self._atomic(a), self._atomic(b)
            same = self.cse.get(f"{a} {t.op} {b}")
            if same is not None:  # computed (and range-checked) already: the same operands
                return same, True
            r = self.tmp()
            ints = f"type({a}) is int" if a == b else f"type({a}) is int and type({b}) is int"
            self.emit(f"{r} = {a} {t.op} {b} if {ints} else None")
            self.emit(f"if {r} is not None and not {INT_MIN} <= {r} <= {INT_MAX}: _ovf()")
            self.cse[f"{a} {t.op} {b}"] = r
            return r, True
        if isinstance(t, ir.Neg):
            a, _ = self.expr(t.term, bound)
            return f"_neg({a})", True
        raise NoCode(f"term {t.dsl()}")

    # patterns against a value held in `src`; binds new variables into `bound`
    def pattern(self, t: ir.Term, src: str, bound: set[str]) -> None:
        if isinstance(t, ir.Var):
            if t.anonymous:
                return
            if t.name in bound:
                self.emit(f"if {src} != {_var(t.name)}: continue")
            else:
                self.emit(f"{_var(t.name)} = {src}")
                bound.add(t.name)
            return
        if isinstance(t, (ir.Int, ir.Const, ir.Str)):
            self.emit(f"if {src} != {self.const(self.h['_const'](t))}: continue")
            return
        if isinstance(t, ir.Func):
            self.emit(f"if type({src}) is not tuple or len({src}) != {len(t.args) + 1} or {src}[0] != {t.name!r}: continue")
            for i, a in enumerate(t.args):
                self.pattern(a, f"{src}[{i + 1}]", bound)
            return
        if {v.name for v in ir.term_vars(t)} <= bound and not ir.has_anonymous(t):
            code, _ = self.expr(t, bound)
            self.emit(f"if {src} != {code}: continue")
            return
        raise NoCode("a pattern solved through arithmetic")


def compile_clause(head: ir.Atom, body_order: list[ir.Literal], helpers: dict[str, Any], delta_at: int | None = None):
    """A function ``fn(ev) -> set of head tuples`` (a new set per call) for a clause whose body is already in
    evaluation order (:class:`kintsugi.fastpath.Plan`'s order). With ``delta_at`` the
    positive atom at that position reads ``ev.rel((DELTA, pred, arity))`` instead, the
    tuples new in the last round of a semi-naive fixpoint (:mod:`kintsugi.fastrec`)."""
    w = _Writer(helpers)

    def literals(order: list[ir.Literal], bound: set[str], delta_at: int | None) -> None:
        for pos, l in enumerate(order):
            if isinstance(l, ir.TrueLit):
                continue
            if isinstance(l, ir.AtomLit):
                key = ("prev:" + l.atom.pred if l.prev else l.atom.pred, l.atom.arity)
                if pos == delta_at:
                    if l.negated or l.prev:
                        raise NoCode("a delta on a negated or previous-step atom")
                    key = (DELTA, *key)
                args = l.atom.args
                if l.negated:
                    if any(ir.has_anonymous(a) or not {v.name for v in ir.term_vars(a)} <= bound for a in args):
                        # `not p(X, _)`: no tuple with these values at the bound positions
                        ground = [i for i, a in enumerate(args) if not ir.has_anonymous(a) and {v.name for v in ir.term_vars(a)} <= bound]
                        if any(not (isinstance(a, ir.Var) and a.anonymous) for i, a in enumerate(args) if i not in ground):
                            raise NoCode("negation with unbound arguments")
                        parts = [w.expr(args[i], bound) for i in ground]
                        if any(p[1] for p in parts):
                            raise NoCode("negation with `_` and arithmetic")
                        idx = w.rel_part(key, f"index({tuple(ground)!r})")
                        w.emit(f"if ({''.join(p[0] + ', ' for p in parts)}) in {idx}: continue")
                        continue
                    tup = w.values([w.expr(a, bound) for a in args])
                    rows = w.rel_part(key, "tuples")
                    w.emit(f"if {tup} in {rows}: continue")
                    continue
                row = w.tmp()
                if key == ("k_fires", 3) and isinstance(args[0], ir.Int) and not l.prev:
                    w.emit(f"for {row} in ev.fires({args[0].value}):")
                    w.depth += 1
                    w.pattern(args[1], f"{row}[1]", bound)
                    w.pattern(args[2], f"{row}[2]", bound)
                    continue
                ground = [i for i, a in enumerate(args) if not ir.has_anonymous(a) and {v.name for v in ir.term_vars(a)} <= bound]
                if len(ground) == len(args):  # every argument bound: a membership test, no loop to nest
                    tup = w.values([w.expr(a, bound) for a in args])
                    rows = w.rel_part(key, "tuples")
                    w.emit(f"if {tup} not in {rows}: continue")
                    continue
                if ground:
                    vals = w.values([w.expr(args[i], bound) for i in ground])
                    idx = w.rel_part(key, f"index({tuple(ground)!r})")
                    w.emit(f"for {row} in {idx}.get({vals}, ()):")
                else:
                    rows = w.rel_part(key, "tuples")
                    w.emit(f"for {row} in {rows}:")
                w.depth += 1
                for i, a in enumerate(args):
                    if i not in ground:
                        w.pattern(a, f"{row}[{i}]", bound)
                continue
            if isinstance(l, ir.Cmp):
                if isinstance(l.left, ir.Aggregate) or isinstance(l.right, ir.Aggregate):
                    aggregate(l, bound)
                    continue
                lv = {v.name for v in ir.term_vars(l.left)}
                rv = {v.name for v in ir.term_vars(l.right)}
                if l.op == "=" and not lv | rv <= bound:
                    for a, b in ((l.left, l.right), (l.right, l.left)):
                        if isinstance(a, ir.Var) and a.name not in bound and {v.name for v in ir.term_vars(b)} <= bound:
                            code, maybe = w.expr(b, bound)
                            w.emit(f"{_var(a.name)} = {code}")
                            if maybe:
                                w.emit(f"if {_var(a.name)} is None: continue")
                            bound.add(a.name)
                            break
                    else:
                        raise NoCode("assignment")
                    continue
                (a, ma), (b, mb) = w.expr(l.left, bound), w.expr(l.right, bound)
                ta, tb = w.tmp(), w.tmp()
                w.emit(f"{ta} = {a}")
                w.emit(f"{tb} = {b}")
                none = " or ".join([f"{ta} is None"] * ma + [f"{tb} is None"] * mb)
                if l.op in ("=", "!="):
                    test = f"{ta} {'==' if l.op == '=' else '!='} {tb}"
                else:
                    test = f"(({ta} {l.op} {tb}) if type({ta}) is int and type({tb}) is int else _cmp({l.op!r}, {ta}, {tb}))"
                w.emit(f"if {none + ' or ' if none else ''}not {test}: continue")
                continue
            raise NoCode(f"literal {l!r}")

    def aggregate(l: ir.Cmp, bound: set[str]) -> None:
        """``<agg> op T`` / ``T op <agg>`` / ``V = <agg>``: the aggregate's element set filled by
        its own loops (the interpreted plan's order, locals inside), then its value tested
        or bound exactly as :meth:`kintsugi.fastpath.Evaluation.aggregate` and the plan do."""
        agg = l.left if isinstance(l.left, ir.Aggregate) else l.right
        left_is_agg = agg is l.left
        other = l.right if left_is_agg else l.left
        if isinstance(other, ir.Aggregate) or (isinstance(other, ir.Var) and other.anonymous):
            raise NoCode("aggregate against an aggregate or `_`")
        inner_bound = bound & _agg_vars(agg)
        order = Plan(agg.body, set(inner_bound)).order
        elems = w.tmp()
        w.emit(f"{elems} = set()")
        depth = w.depth
        # the aggregate's loops may bind names the body binds later: their own table, dropped after
        outer_cse, w.cse = w.cse, {}
        w.emit("for _once in ONCE:")
        w.depth += 1
        literals(order, inner_bound, None)
        _emit_collect(w, [w.expr(t, inner_bound) for t in agg.terms], f"{elems}.add")
        w.depth = depth
        w.cse = outer_cse
        val = w.tmp()
        w.emit(f"{val} = _aggval({agg.fn!r}, {elems})")
        if l.op == "=" and isinstance(other, ir.Var) and other.name not in bound:
            w.emit(f"{_var(other.name)} = {val}")
            bound.add(other.name)
            return
        code, _ = w.expr(other, bound)
        o = w.tmp()
        w.emit(f"{o} = {code}")
        test = f"_cmp({l.op!r}, {val}, {o})" if left_is_agg else f"_cmp({l.op!r}, {o}, {val})"
        w.emit(f"if {o} is None or not {test}: continue")

    bound: set[str] = set()
    w.emit("for _once in ONCE:")
    w.depth += 1
    literals(body_order, bound, delta_at)
    _emit_collect(w, [w.expr(a, bound) for a in head.args], "out.add")
    pre = "".join(f"    {name} = None\n" for name in w.cached) + ("    rg = ev.rels.get\n" if w.cached else "")
    src = "def clause(ev):\n    out = set()\n" + pre + "\n".join(w.lines) + "\n    return out\n"
    scope = dict(helpers)
    scope["K"] = w.consts
    scope["ONCE"] = (0,)
    scope["NOIDX"] = {}  # never written: a relation without indexes yet
    if w.max_depth > MAX_NESTING:
        raise NoCode(f"{w.max_depth} nested blocks")  # CPython compiles at most 20: the interpreted plan
    try:
        code = compile(src, f"<clause {head.pred}>", "exec")
    except (SyntaxError, RecursionError, MemoryError) as e:  # pragma: no cover - the depth check comes first
        raise NoCode(f"generated code does not compile: {e}") from None
    exec(code, scope)  # noqa: S102 - generated from the checked KB
    fn = scope["clause"]
    fn.source = src
    return fn


def _emit_collect(w, parts: list, into: str) -> None:
    """Emit ``into(tuple)`` for the tuple of ``parts`` ((code, may_be_none) pairs), skipping
    a tuple with an undefined (None) entry when any part may be one."""
    tup = "(" + "".join(p[0] + ", " for p in parts) + ")"
    if any(p[1] for p in parts):
        t = w.tmp()
        w.emit(f"{t} = {tup}")
        w.emit(f"if None not in {t}: {into}({t})")
    else:
        w.emit(f"{into}({tup})")
