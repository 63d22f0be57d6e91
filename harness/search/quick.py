"""What a KB decides on a state, as cheaply as possible, for screening (no proof, no why-not).

``Engine.decide`` explains a state where no rule fires (why-not over every rule) even when
no explanation is asked for; a screen that re-decides hundreds of states per candidate KB
only needs the outcome. :func:`outcome` reads it from the fast path's model: the winner's
action, ground primitive calls and persisted fields as ``Engine.decide(..., trace=False)``
gives them, or ``done``/``none`` as the engine decides them when nothing fires. States
the fast path does not support fall back to ``Engine.decide``.
"""

from __future__ import annotations

from kintsugi.engine import Engine, State
from kintsugi.errors import KintsugiError
from kintsugi.fastpath import Unsupported


def outcome(engine: Engine, state: State) -> tuple:
    """(status, action, rendered calls, persisted fields) of the decision on ``state``;
    ("error", exception name, (), ()) when deciding raises."""
    try:
        if engine.fast is not None:
            try:
                model = engine.fast.model(state)
                d = engine._decide_values(model)
                if d is None:  # nothing fires: "done" when every task is done, else "none" (as Engine._decide_from)
                    tasks, tdone = {repr(f) for f in model.facts("k_task", 2)}, {repr(f) for f in model.facts("k_tdone", 2)}
                    return ("done" if tasks and tasks <= tdone else "none", None, (), ())
                return (d.status, d.action, tuple(c.render() for c in d.calls), d.fields)
            except Unsupported:
                pass
        d = engine.decide(state, validate=False, trace=False)
    except KintsugiError as e:
        return ("error", type(e).__name__, (), ())
    if d.status != "action":
        return (d.status, None, (), ())
    return (d.status, d.action, tuple(c.render() for c in d.calls), d.fields)
