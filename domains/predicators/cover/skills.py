"""Cover's one primitive: ``move_hand(X)`` sends the float32 action X / 10^6 (clipped to [0, 1]).

The KB's operators (pick, place, park) all bind to it; their hand positions come from the
KB's target functions (``pick_at``, ``place_at``) in integer micro-units.
"""

from __future__ import annotations

import numpy as np

from kintsugi.domain import PrimitiveCall
from kintsugi.errors import DomainError

from ..common import ActionSpace

PRIMITIVES = {"move_hand": 1}


def action(calls: tuple[PrimitiveCall, ...], space: ActionSpace, scale: int) -> np.ndarray:
    xs = [c.args[0] for c in calls if c.name == "move_hand"]
    if len(xs) != 1 or len(calls) != 1:
        raise DomainError(f"cover: one move_hand call per step expected, got {[c.render() for c in calls]}")
    return space.clip([xs[0] / scale])
