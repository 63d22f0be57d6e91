"""Cover's one primitive: ``move_hand(X)`` sends the float32 action X / 10^6 (clipped to [0, 1]).

The KB's operators (pick, place, park) all bind to it; their hand positions come from the
KB's target functions (``pick_at``, ``place_at``) in integer micro-units. The action is
built by :meth:`..common.EnvModel.action_from_calls` from :data:`PRIMITIVE_ACTIONS`.
"""

from __future__ import annotations

from ..common import PrimitiveAction, primitive_arities

PRIMITIVE_ACTIONS = {"move_hand": PrimitiveAction((0,))}
PRIMITIVES = primitive_arities(PRIMITIVE_ACTIONS)
