"""What a KB decides on a state, as cheaply as possible, for screening: the outcome of
``Engine.decide(..., trace=False)`` (no proof, no why-not)."""

from __future__ import annotations

from kintsugi.engine import Engine, State
from kintsugi.errors import KintsugiError


def outcome(engine: Engine, state: State) -> tuple:
    """(status, action, rendered calls, persisted fields) of the decision on ``state``;
    ("error", exception name, (), ()) when deciding raises; no action, calls or fields
    when no rule fires."""
    try:
        d = engine.decide(state, validate=False, trace=False)
    except KintsugiError as e:
        return ("error", type(e).__name__, (), ())
    if d.status != "action":
        return (d.status, None, (), ())
    return (d.status, d.action, tuple(c.render() for c in d.calls), d.fields)
