"""The blocks model for the Predicators family machinery (:mod:`..common`).

The rules live in :mod:`.world` (pure functions over feature dictionaries); this module
declares the types, predicates, action space and primitives, and converts between the
family's dtype-faithful :class:`~..common.State` and the world's dictionaries.

Primitives (integer arguments in micro-units, ``value * 10^6``):

* ``pick_at(X, Y, Z)``: the action ``(x, y, z, fingers=0)``, a pick at that pose;
* ``place_at(X, Y, Z)``: the action ``(x, y, z, fingers=1)``: below z = 0.245 a put on the
  table at (x, y, z), above it a stack onto the highest block under (x, y).

Actions are clipped to the action space and cast to float32, as upstream's Box holds them. The layout is :data:`PRIMITIVE_ACTIONS`; the shared
:meth:`..common.EnvModel.action_from_calls` builds the action from it.
"""

from __future__ import annotations

import numpy as np

from ..common import ActionSpace, EnvModel, GroundAtom, ObjectState, ObjectType, Predicate, PrimitiveAction, State, Task
from ..common import feature_dicts as as_dict
from ..common import primitive_arities, state_from_dicts
from . import world as W

BLOCK = ObjectType("block", W.BLOCK_FEATURES)
ROBOT = ObjectType("robot", W.ROBOT_FEATURES)
HORIZON = 100
#: the action is ``(x, y, z, fingers)``; fingers 0 picks, 1 places
PRIMITIVE_ACTIONS = {
    "pick_at": PrimitiveAction((0, 1, 2), ((3, 0.0),)),
    "place_at": PrimitiveAction((0, 1, 2), ((3, 1.0),)),
}


def _pred(fn):
    def holds(state: State, args: tuple[str, ...]) -> bool:
        return bool(fn(as_dict(state), *args))

    return holds


def to_state(d: W.State) -> State:
    objs = []
    for name, feats in d.items():
        if name == W.ROBOT:
            objs.append(ObjectState(name, ROBOT, "float32", tuple(feats[f] for f in ROBOT.features)))
        else:
            objs.append(ObjectState(name, BLOCK, "float64", tuple(feats[f] for f in BLOCK.features)))
    return State(tuple(objs))


def to_atoms(goal) -> tuple[GroundAtom, ...]:
    return tuple(GroundAtom(g[0], tuple((n, "block") for n in g[1:])) for g in goal)


class BlocksModel(EnvModel):
    name = "blocks"
    types = (BLOCK, ROBOT)
    predicates = (
        Predicate("Clear", ("block",), _pred(W.clear)),
        Predicate("GripperOpen", ("robot",), _pred(lambda s, r: W.gripper_open(s))),
        Predicate("Holding", ("block",), _pred(W.holding)),
        Predicate("On", ("block", "block"), _pred(W.on)),
        Predicate("OnTable", ("block",), _pred(W.on_table)),
    )
    goal_predicates = ("On", "OnTable")
    action_space = ActionSpace(W.ACTION_LOW, W.ACTION_HIGH)
    primitive_actions = PRIMITIVE_ACTIONS
    primitives = primitive_arities(PRIMITIVE_ACTIONS)
    scale = 10**6

    def generate_tasks(self, rng: np.random.Generator, num: int, split: str) -> list[Task]:
        sizes = W.NUM_BLOCKS_TEST if split == "test" else W.NUM_BLOCKS_TRAIN
        return [Task(to_state(init), to_atoms(goal)) for init, goal in W.generate_tasks_from(rng, num, sizes)]

    def transition(self, state: State, action: np.ndarray) -> State:
        self.check_action(action)
        return state_from_dicts(W.step(as_dict(state), [float(v) for v in action]), state)
