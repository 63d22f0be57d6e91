"""The fast path's model view: a :class:`kintsugi.matching.Model` over an evaluation.

:class:`FastModel` has the same ``lookup``/``holds``/``args`` and a read-only
``ctl.symbolic_atoms`` as a clingo model, so the engine selects the winner, binds the skill
and builds the proof with the code it uses on clingo; atoms are computed on demand by the
:class:`kintsugi.fastpath.Evaluation` behind it, and their clingo symbols are made once per
engine. ``facts`` gives a relation's atoms as state facts directly (the next-step fields).
"""

from __future__ import annotations

import weakref
from typing import Any

import clingo

from .facts import symbol_to_fact
from .fastplan import EMPTY, from_symbol, order_key, to_symbol
from .proof import Model

# the evaluation behind a model is kintsugi.fastpath's Evaluation; it is not imported here,
# not even for type checking: fastpath imports this module
SYMBOLS_SIZE = 100_000  # atoms whose clingo symbols (or facts) are kept per engine (all cleared when full)


class _Atom:
    __slots__ = ("symbol",)
    is_fact = True
    is_external = False

    def __init__(self, symbol: clingo.Symbol) -> None:
        self.symbol = symbol


class _SymbolicAtoms:
    """The part of ``clingo.SymbolicAtoms`` a model reader uses, over the fast path's atoms."""

    def __init__(self, model: "FastModel") -> None:
        self._m = weakref.proxy(model)  # no reference cycle: a model is freed when dropped

    def by_signature(self, name: str, arity: int, positive: bool = True):
        return [_Atom(s) for s in self._m._by_signature(name, arity)] if positive else []

    def __getitem__(self, sym: clingo.Symbol):
        return _Atom(sym) if self._m.holds(sym) else None

    def __contains__(self, sym: clingo.Symbol) -> bool:
        return self._m.holds(sym)


class _Ctl:
    def __init__(self, model: "FastModel") -> None:
        self.symbolic_atoms = _SymbolicAtoms(model)


def _first(pair: tuple) -> Any:
    return pair[0]


def _order(t: tuple) -> tuple:
    return tuple([order_key(v) for v in t])


class FastModel(Model):
    """:class:`kintsugi.proof.Model` over a fast-path evaluation (atoms computed on demand)."""

    def __init__(self, ev: Any, inputs: set[str]):
        self._ctl: _Ctl | None = None
        super().__init__(None, inputs)  # the atoms view (ctl) is made on first use: a no-proof decision reads the tuples
        self.ev = ev

    @property
    def ctl(self) -> "_Ctl":  # type: ignore[override]
        c = self._ctl
        if c is None:
            c = self._ctl = _Ctl(self)
        return c

    @ctl.setter
    def ctl(self, value: "_Ctl | None") -> None:
        self._ctl = value

    def _by_signature(self, pred: str, arity: int) -> list[clingo.Symbol]:
        key = (pred, arity)
        out = self._sig.get(key)
        if out is None:
            rel = self.ev.rel(key)
            out = rel.syms  # a memoised relation keeps its symbols from step to step
            if out is None:
                if arity == 0:
                    out = [clingo.Function(pred)] if rel.tuples else []
                else:
                    # (clingo order key, symbol) per atom, kept by the engine: atoms repeat
                    # from step to step and building a symbol goes through clingo's C API
                    known = self.ev.fp.symbols
                    if len(known) > SYMBOLS_SIZE:
                        known.clear()
                    rows = []
                    for t in rel.tuples:
                        got = known.get((pred, t))
                        if got is None:
                            got = known[(pred, t)] = (tuple([order_key(v) for v in t]), clingo.Function(pred, [to_symbol(v) for v in t]))
                        rows.append(got)
                    rows.sort(key=_first)
                    out = [r[1] for r in rows]
                if rel is not EMPTY:
                    rel.syms = out
            self._sig[key] = out
        return out

    def first(self, pred: str, arity: int) -> tuple | None:
        """The argument values of the first atom of ``pred/arity`` in clingo's symbol order
        (the order of :meth:`lookup`), or None when it has none; no symbol is built."""
        tuples = self.ev.rel((pred, arity)).tuples
        if not tuples:
            return None
        if len(tuples) == 1:
            for t in tuples:
                return t
        return min(tuples, key=_order)  # order_key is one-to-one: no ties

    def facts(self, pred: str, arity: int) -> list[tuple]:
        """The atoms of ``pred/arity`` as state facts (``symbol_to_fact`` of each symbol, kept
        per engine), in no particular order: what the engine persists as next-step fields."""
        rel = self.ev.rel((pred, arity))
        if not rel.tuples:
            return []
        known = self.ev.fp.facts
        if len(known) > SYMBOLS_SIZE:
            known.clear()
        out = []
        for t in rel.tuples:
            f = known.get((pred, t))
            if f is None:
                f = known[(pred, t)] = symbol_to_fact(clingo.Function(pred, [to_symbol(v) for v in t]))
            out.append(f)
        return out

    def _key(self, sym: clingo.Symbol) -> Any:
        got = _KEYS.get(sym)
        if got is None:
            if len(_KEYS) > SYMBOLS_SIZE:
                _KEYS.clear()
            if sym.type != clingo.SymbolType.Function or not sym.positive:
                got = _KEYS[sym] = False
            else:
                args = tuple([from_symbol(a) for a in self.args(sym)])
                got = _KEYS[sym] = ((sym.name, len(args)), args)
        return got

    def holds(self, sym: clingo.Symbol) -> bool:
        got = self._key(sym)
        return got is not False and got[1] in self.ev.rel(got[0]).tuples

    def is_input(self, sym: clingo.Symbol) -> bool:
        # as Model.is_input (``sym.name in inputs and holds``); a negative or non-function
        # symbol never holds, so it is never an input either
        got = self._key(sym)
        return got is not False and got[0][0] in self.inputs and got[1] in self.ev.rel(got[0]).tuples

    def args(self, sym: clingo.Symbol) -> tuple[clingo.Symbol, ...]:
        """``sym.arguments``, kept for every model (a symbol's arguments never change; each
        access through the C API builds new objects, and proofs repeat symbols from step to step)."""
        a = _ARGS.get(sym)
        if a is None:
            if len(_ARGS) > SYMBOLS_SIZE:
                _ARGS.clear()
            a = _ARGS[sym] = tuple(sym.arguments)
        return a


#: per process, for every model: a symbol's arguments, and the relation key and argument
#: values :meth:`FastModel.holds` looks it up by (False: not a positive function); pure
#: functions of the symbol (proofs of reported episodes read the same symbols step after step)
_ARGS: dict = {}
_KEYS: dict = {}
