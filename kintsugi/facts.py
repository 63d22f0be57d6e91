"""Facts and states, below the engine: a fact is a tuple ``(predicate, args...)`` whose
arguments are ints, strings or compounds ``[name, args...]``; a :class:`State` is the
frozen set of facts one decision is given (S0 raw facts and the previous step's L0
fields). Here facts are converted to ASP text and clingo symbols and back.

The engine (:mod:`kintsugi.engine`) and the state files (:mod:`kintsugi.states`) both
build on this; every name here is importable from :mod:`kintsugi.engine` as well.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from typing import Any, Iterable

import clingo

from . import ir
from .errors import StateError

IDENT_RE = re.compile(r"[a-z_][A-Za-z0-9_']*\Z")


# ------------------------------------------------------------------ values


def value_to_asp(v: Any) -> str:
    if isinstance(v, bool):
        raise StateError(f"booleans are not fact arguments: {v!r}")
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return v if IDENT_RE.match(v) and not v.startswith("k_") else ir.quote(v)
    if isinstance(v, (list, tuple)) and v and isinstance(v[0], str):
        return f"{v[0]}({','.join(value_to_asp(x) for x in v[1:])})"
    raise StateError(f"unsupported fact argument {v!r} (use int, str or [name, args...])")


def symbol_to_value(s: clingo.Symbol) -> Any:
    if s.type == clingo.SymbolType.Number:
        return s.number
    if s.type == clingo.SymbolType.String:
        return s.string
    if s.type == clingo.SymbolType.Function and not s.arguments and s.name:
        return s.name
    return str(s)


@functools.lru_cache(maxsize=1 << 16)
def fact_to_asp(fact: tuple) -> str:
    if not fact or not isinstance(fact[0], str) or not IDENT_RE.match(fact[0]):
        raise StateError(f"a fact is [predicate, args...] with a lowercase predicate name, got {list(fact)!r}")
    if len(fact) == 1:
        return fact[0]
    return f"{fact[0]}({','.join(value_to_asp(v) for v in fact[1:])})"


def value_to_symbol(v: Any) -> clingo.Symbol:
    if isinstance(v, int):
        return clingo.Number(v)
    if isinstance(v, str):
        return clingo.Function(v) if IDENT_RE.match(v) and not v.startswith("k_") else clingo.String(v)
    return clingo.Function(v[0], [value_to_symbol(x) for x in v[1:]])


def fact_to_symbol(fact: tuple) -> clingo.Symbol:
    return clingo.Function(fact[0], [value_to_symbol(v) for v in fact[1:]])


def symbol_to_fact(s: clingo.Symbol) -> tuple:
    return (s.name, *(symbol_to_value(a) if a.type != clingo.SymbolType.Function or not a.arguments else _compound(a) for a in s.arguments))


def _compound(s: clingo.Symbol):
    return [s.name, *(symbol_to_value(a) if a.type != clingo.SymbolType.Function or not a.arguments else _compound(a) for a in s.arguments)]


def _freeze(v):
    return tuple(_freeze(x) for x in v) if isinstance(v, (list, tuple)) else v


def _plain(f: Any) -> bool:
    """A tuple of str and int only (exactly those types: no bool, no subclass): frozen as it is."""
    if type(f) is not tuple:
        return False
    for x in f:
        t = type(x)
        if t is not str and t is not int:
            return False
    return True


def _fact_order(f: tuple) -> tuple:
    """The order of facts in a :class:`State`: argument by argument, type name then text."""
    return tuple([(type(x).__name__, str(x)) for x in f])


def _fact_order_text(f: tuple) -> str | None:
    """``_fact_order`` as one string that sorts the same way (the parts joined by NUL, which
    sorts below every other character), or None when a text holds a NUL itself."""
    parts = []
    for x in f:
        parts.append(type(x).__name__)
        parts.append(str(x))
    text = "\0".join(parts)
    return None if text.count("\0") != len(parts) - 1 else text


#: ``_fact_order_text`` of plain facts (rollout states repeat most facts from step to step);
#: exact because two equal plain facts have the same types and texts
_ORDER: dict[tuple, str | None] = {}


def _canonical(facts: Iterable[tuple]) -> tuple[tuple, ...]:
    """Frozen, deduplicated (the first of equal facts is kept) and sorted by ``_fact_order``."""
    order = _ORDER
    if len(order) > 100_000:
        order.clear()
    if type(facts) is tuple:
        # already canonical (an adapter may emit its facts in this order): plain facts whose
        # keys strictly increase are distinct and sorted, so the tuple is its own result
        last = ""
        for f in facts:
            if not _plain(f):
                break
            k = order.get(f, order)
            if k is order:
                k = order[f] = _fact_order_text(f)
            if k is None or k <= last:  # every key is longer than ""
                break
            last = k
        else:
            return facts
    seen: dict = {}
    for f in facts:
        if _plain(f):
            seen.setdefault(f, True)
        else:
            seen.setdefault(_freeze(f), False)
    keyed = []
    for f, plain in seen.items():
        if plain:
            k = order.get(f, order)
            if k is order:
                k = order[f] = _fact_order_text(f)
        else:
            k = _fact_order_text(f)
        if k is None:  # a NUL inside a text: the tuple order
            return tuple(sorted(seen, key=_fact_order))
        keyed.append((k, f))
    keyed.sort(key=_first)
    return tuple([f for _, f in keyed])


def _first(pair: tuple) -> Any:
    return pair[0]


# ------------------------------------------------------------------ state


@dataclass(frozen=True)
class State:
    """Facts given to one decision: S0 raw facts and the previous step's L0 fields."""

    facts: tuple[tuple, ...] = ()
    prev: tuple[tuple, ...] = ()

    @staticmethod
    def of(facts: Iterable[tuple] = (), prev: Iterable[tuple] = ()) -> "State":
        """The facts frozen (lists -> tuples), deduplicated and sorted by ``_fact_order``."""
        return State(_canonical(facts), _canonical(prev))

    def to_json(self) -> dict:
        return {"facts": [list(f) for f in self.facts], "prev": [list(f) for f in self.prev]}
