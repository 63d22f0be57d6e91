"""The adapter's continuous controllers: ground skill calls -> one 4-dim MetaWorld action.

The KB decides which skill runs and with which target (integer millimetres, computed
by its ``target`` entries); these primitives only turn that into an action
``[dx, dy, dz, effort]`` in [-1, 1]^4. MetaWorld moves the hand's mocap by
``dx * 1 cm`` per step and drives the fingers with ``effort`` (+1 closes, -1 opens).
The controllers close the loop on the *exact* hand position of the latest
observation (they are the low-level substrate; the KB sees the quantized one).

Primitives (declared in ``contract.kb``):

``move_to(X, Y, Z, G)``
    proportional move to the point (X, Y, Z) mm with gain G:
    ``d = clip(G * (target - hand) / 1000, -1, 1)`` per axis (G = 10 reaches full
    speed 10 cm away; G = 25 at 4 cm).
``push_along(DX, DY, DZ, S)``
    constant velocity along the direction (DX, DY, DZ) at S percent of full speed,
    whatever the hand's position (pressing, pushing and pulling against resistance).
``hold()``
    no motion.
``grip(E)``
    finger effort in percent, -100 (open) .. 100 (close). The effort is latched: a
    step whose skill sends no ``grip`` keeps the previous one (open at reset).
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from kintsugi.domain import PrimitiveCall
from kintsugi.errors import DomainError

PRIMITIVES = {"move_to": 4, "push_along": 4, "hold": 0, "grip": 1}


class Controller:
    """Turns the ground calls of one decision into an action; holds the latched effort."""

    def __init__(self) -> None:
        self.effort = -1.0

    def reset(self) -> None:
        self.effort = -1.0

    def action(self, calls: Iterable[PrimitiveCall], hand: Sequence[float]) -> np.ndarray:
        # plain floats (the same IEEE doubles NumPy would compute, clipped the same way):
        # NumPy on 3-vectors costs more than the arithmetic
        delta = (0.0, 0.0, 0.0)
        for call in calls:
            arity = PRIMITIVES.get(call.name)
            if arity is None:
                raise DomainError(f"the metaworld adapter has no primitive {call.name!r} (has: {', '.join(PRIMITIVES)})")
            if len(call.args) != arity or not all(isinstance(a, int) and not isinstance(a, bool) for a in call.args):
                raise DomainError(f"primitive {call.name} takes {arity} integer argument(s), got {call.render()}")
            if call.name == "move_to":
                x, y, z, gain = call.args
                hx, hy, hz = hand.tolist() if isinstance(hand, np.ndarray) else (float(h) for h in hand)
                delta = (_clip(gain * (x / 1000.0 - hx)), _clip(gain * (y / 1000.0 - hy)), _clip(gain * (z / 1000.0 - hz)))
            elif call.name == "push_along":
                dx, dy, dz, speed = call.args
                norm = math.sqrt(dx * dx + dy * dy + dz * dz)
                s = speed / 100.0
                delta = (0.0, 0.0, 0.0) if norm == 0 else (_clip(dx / norm * s), _clip(dy / norm * s), _clip(dz / norm * s))
            elif call.name == "hold":
                delta = (0.0, 0.0, 0.0)
            elif call.name == "grip":
                self.effort = _clip(call.args[0] / 100.0)
        return np.array([delta[0], delta[1], delta[2], self.effort], dtype=np.float32)


def _clip(v: float) -> float:
    """``np.clip(v, -1.0, 1.0)`` on one float."""
    return -1.0 if v < -1.0 else 1.0 if v > 1.0 else v
