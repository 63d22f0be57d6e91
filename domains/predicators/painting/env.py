"""The painting model for the Predicators family machinery (:mod:`..common`).

The rules live in :mod:`.world` (pure functions over feature dictionaries, float32 as
upstream); this module declares the types, predicates, action space and primitives and
converts between the family's :class:`~..common.State` and the world's dictionaries.

Primitives (integer arguments in micro-units, ``value * 10^6``). Each fills upstream's
8-dim action ``(x, y, z, grasp, pickplace, wash, dry, colour)`` so that exactly one
operation has the smallest affinity:

* ``pick(X, Y, Z, G)``: ``pickplace = 1``: a pick with grasp G at (x, y, z), or, when y is
  inside the box, opening the lid;
* ``wash(V)``: ``wash = V`` (wetness becomes V, dirtiness drops by V);
* ``dry(V)``: ``dry = V`` (wetness becomes 1 - V);
* ``paint(C)``: ``colour = C``;
* ``place(X, Y, Z)``: ``pickplace = -1``: a place at (x, y, z).

The other values are 0 (x defaults to the objects' x). Actions are clipped to the action
space and cast to float32. The layout is :data:`PRIMITIVE_ACTIONS`; the shared
:meth:`..common.EnvModel.action_from_calls` builds the action from it.
"""

from __future__ import annotations

import numpy as np

from ..common import ActionSpace, EnvModel, GroundAtom, ObjectState, ObjectType, Predicate, PrimitiveAction, State, Task
from ..common import feature_dicts as as_dict
from ..common import primitive_arities, state_from_dicts
from . import world as W

TYPES = {name: ObjectType(name, feats) for name, feats in W.FEATURES.items()}
HORIZON = 100
#: the action is ``(x, y, z, grasp, pickplace, wash, dry, colour)``
PRIMITIVE_ACTIONS = {
    "pick": PrimitiveAction((0, 1, 2, 3), ((4, 1.0),)),
    "wash": PrimitiveAction((5,)),
    "dry": PrimitiveAction((6,)),
    "paint": PrimitiveAction((7,)),
    "place": PrimitiveAction((0, 1, 2), ((4, -1.0),)),
}


def to_state(d: W.State) -> State:
    objs = []
    for name, feats in d.items():
        t = TYPES[W.type_of(name)]
        objs.append(ObjectState(name, t, "float32", tuple(feats[f] for f in t.features)))
    return State(tuple(objs))


def to_atoms(goal) -> tuple[GroundAtom, ...]:
    return tuple(GroundAtom(g[0], ((g[1], "obj"), (g[2], W.type_of(g[2])))) for g in goal)


def _obj(fn):
    def holds(state: State, args: tuple[str, ...]) -> bool:
        return bool(fn(as_dict(state), args[0]))

    return holds


def _not(fn):
    def holds(state: State, args: tuple[str, ...]) -> bool:
        return not fn(as_dict(state), args[0])

    return holds


class PaintingModel(EnvModel):
    name = "painting"
    types = tuple(TYPES[n] for n in sorted(TYPES))
    predicates = (
        Predicate("GripperOpen", ("robot",), lambda s, a: W.gripper_open(as_dict(s))),
        Predicate("Holding", ("obj",), _obj(W.is_held)),
        Predicate("HoldingSide", ("obj",), _obj(lambda s, o: s[o]["grasp"] < W.SIDE_GRASP_THRESH)),
        Predicate("HoldingTop", ("obj",), _obj(lambda s, o: s[o]["grasp"] > W.TOP_GRASP_THRESH)),
        Predicate("InBox", ("obj", "box"), _obj(W.in_box)),
        Predicate("InShelf", ("obj", "shelf"), _obj(W.in_shelf)),
        Predicate("IsBoxColor", ("obj", "box"), _obj(W.is_box_color)),
        Predicate("IsClean", ("obj",), _not(W.is_dirty)),
        Predicate("IsDirty", ("obj",), _obj(W.is_dirty)),
        Predicate("IsDry", ("obj",), _not(W.is_wet)),
        Predicate("IsOpen", ("lid",), lambda s, a: W.is_open(as_dict(s))),
        Predicate("IsShelfColor", ("obj", "shelf"), _obj(W.is_shelf_color)),
        Predicate("IsWet", ("obj",), _obj(W.is_wet)),
        Predicate("NotOnTable", ("obj",), _not(W.on_table)),
        Predicate("OnTable", ("obj",), _obj(W.on_table)),
    )
    goal_predicates = ("InBox", "InShelf", "IsBoxColor", "IsShelfColor")
    action_space = ActionSpace(W.ACTION_LOW, W.ACTION_HIGH)
    primitive_actions = PRIMITIVE_ACTIONS
    primitives = primitive_arities(PRIMITIVE_ACTIONS)
    #: x defaults to the objects' x
    action_default = (W.OBJ_X, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    scale = 10**6

    def generate_tasks(self, rng: np.random.Generator, num: int, split: str) -> list[Task]:
        sizes = W.NUM_OBJS_TEST if split == "test" else W.NUM_OBJS_TRAIN
        return [Task(to_state(init), to_atoms(goal)) for init, goal in W.generate_tasks_from(rng, num, sizes)]

    def transition(self, state: State, action: np.ndarray) -> State:
        self.check_action(action)
        return state_from_dicts(W.step(as_dict(state), [float(v) for v in action]), state)
