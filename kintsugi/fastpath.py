"""The fast path: the compiled program evaluated in Python, first match, static part once.

``FastPath(engine).model(state)`` returns a :class:`FastModel`, a drop-in for
:class:`kintsugi.proof.Model` (the same ``lookup``/``holds``/``args`` and a read-only
``ctl.symbolic_atoms`` view), so the engine selects the winner, binds the skill and
builds the proof with exactly the code it uses on a clingo model.

What it evaluates is the compiled program itself (the logical clauses of
:class:`kintsugi.compiler.Program`, not the KB source), with clingo's semantics:

* a predicate is computed the first time something reads it, one strongly connected
  component at a time (a recursive component by semi-naive rounds, :mod:`kintsugi.fastrec`);
* predicates that read no S0 fact and no previous-step field (task tables, ontology,
  ``k_rank``) are computed once per engine and shared by every decision;
* ``k_fires`` is computed per candidate, and the winner by trying candidates in rank
  order (``k_best``/``k_win`` of the program): the first candidate that fires wins, so a
  decision evaluates only what the candidates down to the winner read, the L0 fields
  and the task atoms;
* decide on change: a component that reads state is memoised on the exact contents of
  the S0 and previous-step relations it reads, transitively (its atoms are a function
  of those, the program being stratified), so a step pays only for the components whose
  inputs changed; bounded (``MEMO_SIZE`` entries, then cleared); a component whose memo
  rarely hits (inputs that change every step) is not memoised for a while, then probed again;
* clause bodies run as generated Python functions (:mod:`kintsugi.fastcode`), or as
  interpreted plans (:mod:`kintsugi.fastplan`) for the few shapes it does not write;
* values follow clingo: ``/`` truncates toward zero, ``\\`` takes the sign of the
  dividend, undefined arithmetic drops the rule instance, comparisons use clingo's
  symbol order, ``#min {}`` is ``#sup`` and ``#max {}`` is ``#inf``.

Anything it does not model (classical negation of a constant, a clause it cannot
order safely, integers outside clingo's 32 bits) raises :class:`Unsupported`, and the
engine grounds that state with clingo instead.
"""

from __future__ import annotations

from typing import Any


from . import ir
from .compiler import CClause
from .fastcode import NoCode, compile_clause
from .fastmodel import FastModel
from .fastrec import delta_variants, fixpoint
from .fastsplit import split_clauses
from .graphs import components
from .fastplan import CAND, EMPTY, INT_MAX, SUP, Env, Plan, Rel, Text, Unsupported, _aggval, _arith, _cmp, _const, _int, _lvars, order_key, state_value, term_fn

__all__ = ["FastPath", "FastModel", "Evaluation", "Unsupported", "Text", "SUP", "order_key"]

SPECIAL = ("k_best", "k_win")
COMPILE = True  # clause bodies as generated Python functions (kintsugi.fastcode)
SEMI_NAIVE = True  # recursive components by delta rounds (kintsugi.fastrec), else naive iteration
MEMO_SIZE = 20_000  # memoised components (all cleared when full: bounded memory)
MEMO_INPUTS = 256  # a component is memoised only when its input relations hold at most this many tuples
#: a component whose memo hits fewer than 1 in MEMO_RATE of MEMO_PROBE lookups is not memoised
#: for the next MEMO_PAUSE evaluations (its inputs change nearly every step: the key and the
#: stored entry cost more than they save), then probed again; the atoms are the same either way
MEMO_PROBE, MEMO_RATE, MEMO_PAUSE = 128, 16, 4096


def _func(t: tuple) -> tuple | None:
    return None if None in t else t


def _neg(v: Any) -> Any:
    if type(v) is int:
        return _int(-v)
    raise Unsupported("classical negation of a term")


def _ovf() -> None:
    _int(INT_MAX + 1)  # raises Unsupported, as _arith does for an integer outside 32 bits


HELPERS = {"_ovf": _ovf, "_aggval": _aggval, "_arith": _arith, "_cmp": _cmp, "_const": _const, "_func": _func, "_neg": _neg}


class _Clause:
    __slots__ = ("head", "plan", "key", "fn", "_atom", "variants")

    def __init__(self, c: CClause) -> None:
        self.key = (c.head.pred, c.head.arity)
        self.plan = Plan(c.body, set(), _clause_vars(c))
        self.head = tuple(term_fn(a) for a in c.head.args)
        self._atom = c.head
        self.fn: Any = _LATER if COMPILE else None  # written on first use (engine start stays cheap)
        #: in a recursive component: its semi-naive delta variants (kintsugi.fastrec), once written
        self.variants: Any = _LATER

    def heads(self, ev: "Evaluation") -> list[tuple]:
        """The clause's head tuples in this evaluation (undefined instances dropped)."""
        fn = self.fn
        if fn is _LATER:
            fn = self.write()
        if fn is not None:
            return fn(ev)
        return [v for v in [tuple([f(env) for f in self.head]) for env in self.plan.run(ev, {})] if None not in v]

    def write(self) -> Any:
        """Write the clause's function (None when it has no code: its plan is interpreted)."""
        try:
            self.fn = compile_clause(self._atom, self.plan.order, HELPERS)
        except NoCode:
            self.fn = None
        return self.fn


_LATER = object()


def _functions(clauses: list[_Clause]) -> list:
    """What computes each clause's head tuples as a new set: its written function, else its
    plan (through ``heads``); called after every clause has been evaluated once (so written if
    it can be)."""
    return [c.fn if c.fn is not None and c.fn is not _LATER else _as_set(c.heads) for c in clauses]


def _as_set(heads):
    return lambda ev: set(heads(ev))


def _union(fns: list, ev: "Evaluation") -> set:
    """The head tuples of every function of ``fns`` (each returns a new set) in one set."""
    if not fns:
        return set()
    out = fns[0](ev)
    for fn in fns[1:]:
        out |= fn(ev)
    return out


_STATIC, _SELECT, _FIRES, _DYNAMIC, _NONE, _CAND = (object() for _ in range(6))


class _Node:
    """What an evaluation needs about one relation (or one candidate's k_fires atoms): how
    it is obtained, its component, the inputs its memo key reads, its memo statistics
    ([lookups, hits, evaluations left without memo])."""

    __slots__ = ("kind", "members", "clauses", "recursive", "comp", "inputs", "stats", "fns")


def _clause_vars(c: CClause) -> set[str]:
    out = {v.name for v in ir.term_vars_many(c.head.args)}
    for l in c.body:
        out |= _lvars(l)
    return out


# ------------------------------------------------------------------ program


class FastPath:
    """The engine's compiled program, prepared for evaluation in Python."""

    def __init__(self, engine) -> None:
        prog = engine.program
        self.engine = engine
        self.inputs = {(n, len(engine.checked.signatures[n].types)) for n in engine.fact_keys}
        self.prev_inputs = {("prev:" + n, len(engine.checked.signatures[n].types)) for n in engine.field_keys}
        self.clauses: dict[tuple, list[_Clause]] = {}
        self.cand_clauses: dict[int, list[_Clause]] = {}
        for c in split_clauses([c for c in prog.clauses if c.logical], self.inputs):
            if c.head.pred == "k_fires" and isinstance(c.head.args[0], ir.Int):
                self.cand_clauses.setdefault(c.head.args[0].value, []).append(_Clause(c))
            elif c.head.pred == "k_fires":
                raise Unsupported("a k_fires clause without a candidate index")
            else:
                self.clauses.setdefault((c.head.pred, c.head.arity), []).append(_Clause(c))
        self.ranked = [c.index for c in sorted(prog.candidates, key=lambda c: (-c.priority, c.order, c.index))]
        self.rank = {i: k for k, i in enumerate(self.ranked)}
        self._sccs()
        self.static: dict[tuple, Rel] = {}
        self._plans: dict[tuple, tuple] = {}
        self._facts: dict[tuple, tuple] = {}
        self._prev: dict[tuple, tuple] = {}
        #: decide on change: a dynamic component's atoms, keyed by the input relations it reads
        self.memo: dict[tuple, Any] = {}
        self.memo_size = MEMO_SIZE
        #: per memoised node: [lookups, hits, evaluations left without memo]
        self.memo_stats: dict[tuple, list] = {}
        #: (pred, tuple) -> (clingo order key, clingo symbol) of atoms a model was asked for
        self.symbols: dict[tuple, tuple] = {}
        #: (pred, tuple) -> the atom as a state fact (FastModel.facts)
        self.facts: dict[tuple, tuple] = {}
        self.nodes: dict[tuple, _Node] = {}

    # dependency graph: a node is a predicate key or (CAND, i), candidate i's k_fires atoms
    def _reads(self, node: tuple) -> set[tuple]:
        out: set[tuple] = set()
        cls = self.cand_clauses.get(node[1], []) if node[0] == CAND else self.clauses.get(node, [])
        for c in cls:
            out |= c.plan.reads | c.plan.negreads
        if node == ("k_fires", 3):
            out |= {(CAND, i) for i in self.cand_clauses}
        return out

    def _sccs(self) -> None:
        nodes = set(self.clauses) | {(CAND, i) for i in self.cand_clauses} | {("k_fires", 3)}
        graph = {n: {m for m in self._reads(n) if m in nodes} for n in nodes}
        self.scc: dict[tuple, frozenset] = {}
        comps = components(sorted(nodes, key=str), lambda v: sorted(graph[v], key=str))
        for members in comps:
            fz = frozenset(members)
            for w in members:
                self.scc[w] = fz
        for comp in set(self.scc.values()):
            rec = len(comp) > 1 or any(n in graph[n] for n in comp)
            if not rec:
                continue
            for n in comp:
                cls = self.cand_clauses.get(n[1], []) if n[0] == CAND else self.clauses.get(n, [])
                for c in cls:
                    if c.plan.negreads & comp:
                        raise Unsupported("negation or an aggregate inside a recursive component")
        # static: reads no S0 fact, no previous-step field and no candidate, transitively
        dynamic = {n for n in nodes if n[0] in SPECIAL or n[0] in (CAND, "k_fires")}
        changed = True
        while changed:
            changed = False
            for n in nodes:
                if n not in dynamic and any(m in dynamic or m in self.inputs or m[0].startswith("prev:") for m in graph[n] | self._reads(n)):
                    dynamic.add(n)
                    changed = True
        self.is_static = {n: n not in dynamic for n in nodes}
        # the S0 / previous-step relations each node reads, transitively: a dynamic
        # component's atoms are a function of exactly these (the program is stratified)
        self.inputs_of: dict[tuple, tuple] = {}
        inputs: dict[frozenset, frozenset] = {}
        for members in comps:  # a component comes after every component it reads
            comp = self.scc[members[0]]
            out: set = set()
            for n in comp:
                for m in self._reads(n):
                    if m in self.inputs or m[0].startswith("prev:"):
                        out.add(m)
                    elif m in graph and m not in comp:
                        out |= inputs[self.scc[m]]
            inputs[comp] = frozenset(out)
            keys = tuple(sorted(out))
            for n in comp:
                self.inputs_of[n] = keys

    def kind(self, key: tuple) -> object:
        """How an evaluation gets relation ``key``: _STATIC, _SELECT, _FIRES, _DYNAMIC or _NONE."""
        if self.is_static.get(key):
            return _STATIC
        if key[0] in SPECIAL:
            return _SELECT
        if key == ("k_fires", 3):
            return _FIRES
        return _DYNAMIC if key in self.clauses else _NONE

    def node(self, key: tuple) -> "_Node":
        """The evaluation record of relation ``key`` (or ``(CAND, i)``), built on first use."""
        n = _Node()
        n.kind = _CAND if key[0] == CAND else self.kind(key)
        n.members, n.clauses, n.recursive, n.comp = [key], [], False, frozenset([key])
        if n.kind is _CAND:
            n.clauses = self.cand_clauses.get(key[1], [])
        elif n.kind is _DYNAMIC or n.kind is _STATIC:
            n.members, n.clauses, n.recursive = self.plan_of(key)
            n.comp = self.scc.get(key, n.comp)
        n.inputs = self.inputs_of.get(key, ())
        n.stats = self.memo_stats.setdefault(key, [0, 0, 0])
        #: a non-recursive node's clause functions (``_Clause.heads`` without its indirection),
        #: once every one of them has been written
        n.fns = None
        self.nodes[key] = n
        return n

    def plan_of(self, key: tuple) -> tuple:
        """(members, clauses, recursive) of the component that defines ``key``."""
        got = self._plans.get(key)
        if got is None:
            comp = self.scc.get(key, frozenset([key]))
            members = sorted(comp, key=str)
            clauses = [c for m in members for c in self.clauses.get(m, [])]
            recursive = len(comp) > 1 or any(m in c.plan.reads for c in clauses for m in comp)
            got = self._plans[key] = (members, clauses, recursive)
        return got

    def prepare(self) -> int:
        """Write every clause function now rather than on first use (the same functions):
        a process about to fork workers calls it so that they inherit them. Returns how many
        were written."""
        n = 0
        if not COMPILE:
            return n
        for cls in [*self.clauses.values(), *self.cand_clauses.values()]:
            for c in cls:
                if c.fn is _LATER:
                    c.write()
                    n += 1
        return n

    def model(self, state) -> "FastModel":
        ev = Evaluation(self, state)
        return FastModel(ev, self.engine.input_preds)


class Evaluation:
    """One decision: the state's relations and the predicates computed so far."""

    def __init__(self, fp: FastPath, state) -> None:
        self.fp = fp
        self.rels: dict[tuple, Rel] = {}
        self.cands: dict[int, set] = {}
        prev_all: set = set()
        conv = fp._facts
        if len(conv) > 100_000:
            conv.clear()
        rels = self.rels
        for f in state.facts:
            got = conv.get(f)
            if got is None:
                got = conv[f] = ((f[0], len(f) - 1), tuple([state_value(v) for v in f[1:]]))
            r = rels.get(got[0])
            if r is None:
                r = rels[got[0]] = Rel()
            r.tuples.add(got[1])
        pconv = fp._prev
        if len(pconv) > 100_000:
            pconv.clear()
        for f in state.prev:
            got = pconv.get(f)
            if got is None:
                args = tuple([state_value(v) for v in f[1:]])
                got = pconv[f] = (("prev:" + f[0], len(f) - 1), args, ((f[0], *args) if args else f[0],))
            r = rels.get(got[0])
            if r is None:
                r = rels[got[0]] = Rel()
            r.tuples.add(got[1])
            prev_all.add(got[2])
        rels[("prev", 1)] = Rel(prev_all)
        if fp.static:  # the static relations computed so far are read from the dict, like the state's
            merged = dict(fp.static)
            merged.update(rels)
            self.rels = merged
        self._fs: dict[tuple, frozenset] = {}
        #: input keys -> their contents as frozensets (False: too large to memoise)
        self._parts: dict[tuple, Any] = {}

    def rel(self, key: tuple) -> Rel:
        r = self.rels.get(key)
        if r is not None:
            return r
        fp = self.fp
        node = fp.nodes.get(key)
        if node is None:
            node = fp.node(key)
        kind = node.kind
        if kind is _DYNAMIC:
            st = node.stats
            if st[2] and node.fns is not None:  # not memoised now (_memo_get), clause functions written (_compute)
                st[2] -= 1
                # stored once complete: a non-recursive relation is not read while it is computed
                r = self.rels[key] = Rel(_union(node.fns, self))
                return r
            mkey, hit = self._memo_get(key, node)
            if hit is not None:
                self.rels.update(hit)
                return self.rels[key]
            self._compute(node, self.rels)
            if mkey is not None:
                self._remember(mkey, {m: self.rels[m] for m in node.members})
            return self.rels[key]
        if kind is _STATIC:
            r = fp.static.get(key)
            if r is None:
                self._compute(node, fp.static)
                r = fp.static[key]
            self.rels[key] = r  # shared, never written: later reads in this decision skip the lookup
            return r
        if kind is _SELECT:
            self._select()
            return self.rels[key]
        if kind is _FIRES:
            out = set()
            for i in fp.cand_clauses:
                out |= self.fires(i)
            r = self.rels[key] = Rel(out)
            return r
        return EMPTY

    def _memo_get(self, key: tuple, node: "_Node") -> tuple:
        """(memo key, memoised value or None); the key is None when ``node`` is not memoised now."""
        st = node.stats
        if st[2]:
            st[2] -= 1
            return None, None
        mkey = self._memo_key(key, node.inputs)
        if mkey is None:
            return None, None
        got = self.fp.memo.get(mkey)
        st[0] += 1
        if got is not None:
            st[1] += 1
        if st[0] >= MEMO_PROBE:
            if st[1] * MEMO_RATE < st[0]:
                st[2] = MEMO_PAUSE
            st[0] = st[1] = 0
        return mkey, got

    def _memo_key(self, key: tuple, inputs: tuple) -> tuple | None:
        """The node and the contents of the input relations it reads, or None when they
        hold more than ``MEMO_INPUTS`` tuples (large states rarely repeat; not memoised)."""
        parts = self._parts.get(inputs)
        if parts is None:
            rels = self.rels
            if sum(len(rels[k].tuples) for k in inputs if k in rels) > MEMO_INPUTS:
                parts = self._parts[inputs] = False
            else:
                fs = self._fs
                out = []
                for k in inputs:
                    f = fs.get(k)
                    if f is None:
                        r = rels.get(k)
                        f = fs[k] = frozenset(r.tuples) if r is not None else frozenset()
                    out.append(f)
                parts = self._parts[inputs] = tuple(out)
        return (key, parts) if parts is not False else None

    def _remember(self, mkey: tuple | None, value) -> None:
        if mkey is None:
            return
        memo = self.fp.memo
        if len(memo) >= self.fp.memo_size:
            memo.clear()
        memo[mkey] = value

    def _compute(self, node: "_Node", store: dict) -> None:
        members, clauses, recursive = node.members, node.clauses, node.recursive
        if not recursive:  # one member, and no clause reads it: no index to drop
            key = members[0]
            if node.fns is not None:  # stored once complete, as in rel()
                store[key] = Rel(_union(node.fns, self))
                return
            rel = store[key] = Rel()
            try:
                for c in clauses:
                    rel.tuples.update(c.heads(self))
                node.fns = _functions(clauses)
            except BaseException:
                store.pop(key, None)
                raise
            return
        for m in members:
            store[m] = Rel()
        if SEMI_NAIVE and COMPILE:
            comp = node.comp
            variants = []
            for c in clauses:
                if c.variants is _LATER:
                    c.variants = delta_variants(c, comp, HELPERS)
                variants.append(c.variants)
            try:
                fixpoint(self, members, clauses, store, variants)
            except BaseException:
                for m in members:
                    store.pop(m, None)
                raise
            return
        try:
            while True:
                grew = False
                for c in clauses:
                    rel = store[c.key]
                    new = c.heads(self)
                    before = len(rel.tuples)
                    rel.tuples.update(new)
                    if len(rel.tuples) != before:
                        grew = True
                        rel.grew()
                if not recursive or not grew:
                    break
        except BaseException:
            for m in members:
                store.pop(m, None)
            raise

    def fires(self, index: int) -> set:
        got = self.cands.get(index)
        if got is None:
            key = (CAND, index)
            node = self.fp.nodes.get(key)
            if node is None:
                node = self.fp.node(key)
            st = node.stats
            if st[2]:  # not memoised now (as _memo_get)
                st[2] -= 1
                mkey = got = None
            else:
                mkey, got = self._memo_get(key, node)
            if got is None:
                if node.fns is None:
                    got = set()
                    for c in node.clauses:
                        got.update(c.heads(self))
                    node.fns = _functions(node.clauses)
                else:
                    got = _union(node.fns, self)
                self._remember(mkey, got)
            self.cands[index] = got
        return got

    def _select(self) -> None:
        """``k_best``/``k_win``: the best-ranked candidate that fires, and its instances."""
        win: set = set()
        best: Any = SUP
        for i in self.fp.ranked:
            got = self.fires(i)
            if got:
                win = got
                best = self.fp.rank[i]
                break
        self.rels[("k_best", 1)] = Rel({(best,)})
        self.rels[("k_win", 3)] = Rel(win)

    def aggregate(self, fn: str, tfns: tuple, inner: Plan, env: Env) -> Any:
        elems = set()
        for e in inner.run(self, env):
            vals = tuple(f(e) for f in tfns)
            if None not in vals:
                elems.add(vals)
        return _aggval(fn, elems)

