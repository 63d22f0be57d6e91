"""Predicators `painting`: task generation, predicates and the transition function.

A re-implementation from the environment's specification (upstream Predicators,
commit 5bd3f5bd; ``../shared/data/predicators/README.md`` lists the details that
matter). Pure Python over plain feature dictionaries; NumPy is used for the random
generator (``numpy.random.default_rng``) and for rounding to float32.

Every feature is float32 upstream. Values are held here as Python floats that are
exact float32 values. Arithmetic follows upstream's NumPy 1.x rules explicitly, so
that the result does not depend on the installed NumPy's promotion rules:

* a float32 scalar with a Python number computes in float64 (the affinities of
  pick, wash, dry and place, the interval tests, the dry transition);
* float32 with float32 computes in float32 (:func:`sub32`: the paint affinity, the
  colour tests, washing's dirtiness);
* ``numpy.allclose`` over two float32 lists works in float32 (:func:`close32`), with
  its relative tolerance of 1e-5;
* a value written into the state is rounded to float32 (:func:`f32`).

State: ``{object name: {feature: float}}`` with objects ``obj0 ..``,
``receptacle_box``, ``box_lid``, ``receptacle_shelf`` and ``robby``.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from ..common import EnvironmentFailure  # upstream's EnvironmentFailure: the episode fails

OBJ_FEATURES = ("pose_x", "pose_y", "pose_z", "dirtiness", "wetness", "color", "grasp", "held")
BOX, LID, SHELF, ROBOT = "receptacle_box", "box_lid", "receptacle_shelf", "robby"
TYPES = {BOX: "box", LID: "lid", SHELF: "shelf", ROBOT: "robot"}
FEATURES = {
    "obj": OBJ_FEATURES,
    "box": ("pose_x", "pose_y", "color"),
    "lid": ("is_open",),
    "shelf": ("pose_x", "pose_y", "color"),
    "robot": ("pose_x", "pose_y", "fingers"),
}

TABLE_LB, TABLE_UB = -10.1, -1.0
TABLE_HEIGHT = 0.2
TABLE_X = 1.65
SHELF_L = 2.0
SHELF_LB = 1.0
SHELF_UB = SHELF_LB + SHELF_L - 0.05
SHELF_X = 1.65
SHELF_Y = (SHELF_LB + SHELF_UB) / 2.0
BOX_S = 0.8
BOX_Y = 0.5
BOX_LB = BOX_Y - BOX_S / 10
BOX_UB = BOX_Y + BOX_S / 10
BOX_X = 1.65
ENV_LB = min(TABLE_LB, SHELF_LB, BOX_LB)
ENV_UB = max(TABLE_UB, SHELF_UB, BOX_UB)
OBJ_HEIGHT = 0.13
OBJ_RADIUS = 0.03
OBJ_X = 1.65
OBJ_Z = TABLE_HEIGHT + OBJ_HEIGHT / 2
PICK_TOL = 1e-2
COLOR_TOL = 1e-2
WETNESS_TOL = 0.5
DIRTINESS_TOL = 0.5
OPEN_FINGERS = 0.8
TOP_GRASP_THRESH = 0.5 + 1e-2
SIDE_GRASP_THRESH = 0.5 - 1e-2
ROBOT_X = TABLE_X - 0.5
NUM_OBJS_TRAIN = (2, 3)
NUM_OBJS_TEST = (3, 4)
LID_OPEN_PROB = 0.3
INITIAL_HOLDING_PROB = 0.5
RTOL = 1e-5

State = dict[str, dict[str, float]]



def f32(v: float) -> float:
    return float(np.float32(v))


def sub32(a: float, b: float) -> float:
    """float32 ``a - b`` for float32 ``a`` and ``b`` (one correctly rounded operation)."""
    return f32(a - b)


_ATOL32 = f32(PICK_TOL)
_RTOL32 = f32(RTOL)


def close32(a: float, b: float) -> bool:
    """One coordinate of ``numpy.allclose`` over float32 arrays with atol 1e-2, in float32."""
    return abs(sub32(a, b)) <= f32(_ATOL32 + f32(_RTOL32 * abs(b)))


ACTION_LOW = tuple(f32(v) for v in (OBJ_X - 1e-2, ENV_LB, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0))
ACTION_HIGH = tuple(f32(v) for v in (OBJ_X + 1e-2, ENV_UB, OBJ_Z + 1e-2, 1.0, 1.0, 1.0, 1.0, 1.0))


def objs_of(state: Mapping[str, Mapping[str, float]]) -> list[str]:
    return sorted(n for n in state if n not in TYPES)


def type_of(name: str) -> str:
    return TYPES.get(name, "obj")


def copy_state(state) -> State:
    return {n: dict(f) for n, f in state.items()}


# ----------------------------------------------------------------------------- predicates


def is_held(state, o: str) -> bool:
    g = state[o]["grasp"]
    return g > TOP_GRASP_THRESH or g < SIDE_GRASP_THRESH


def held_obj(state) -> str | None:
    for o in objs_of(state):
        if is_held(state, o):
            return o
    return None


def on_table(state, o: str) -> bool:
    s = state[o]
    if not TABLE_LB < s["pose_y"] < TABLE_UB:
        return False
    return abs(s["pose_z"] - OBJ_Z) <= 1e-8 + RTOL * abs(OBJ_Z)


def in_box(state, o: str) -> bool:
    return not is_held(state, o) and BOX_LB < state[o]["pose_y"] < BOX_UB


def in_shelf(state, o: str) -> bool:
    return not is_held(state, o) and SHELF_LB < state[o]["pose_y"] < SHELF_UB


def is_box_color(state, o: str) -> bool:
    return abs(sub32(state[o]["color"], state[BOX]["color"])) < COLOR_TOL


def is_shelf_color(state, o: str) -> bool:
    return abs(sub32(state[o]["color"], state[SHELF]["color"])) < COLOR_TOL


def gripper_open(state) -> bool:
    return state[ROBOT]["fingers"] >= OPEN_FINGERS


def is_wet(state, o: str) -> bool:
    return state[o]["wetness"] > WETNESS_TOL


def is_dirty(state, o: str) -> bool:
    return state[o]["dirtiness"] > DIRTINESS_TOL


def is_open(state) -> bool:
    return state[LID]["is_open"] > 0.5


def atoms(state) -> list[str]:
    """Every ground atom that holds, as the fixtures print them, sorted."""
    out = []
    b, s = f"{BOX}:box", f"{SHELF}:shelf"
    for o in objs_of(state):
        a = f"{o}:obj"
        tests = [
            ("InBox", in_box(state, o), f"{a}, {b}"),
            ("InShelf", in_shelf(state, o), f"{a}, {s}"),
            ("IsBoxColor", is_box_color(state, o), f"{a}, {b}"),
            ("IsShelfColor", is_shelf_color(state, o), f"{a}, {s}"),
            ("OnTable", on_table(state, o), a),
            ("NotOnTable", not on_table(state, o), a),
            ("HoldingTop", state[o]["grasp"] > TOP_GRASP_THRESH, a),
            ("HoldingSide", state[o]["grasp"] < SIDE_GRASP_THRESH, a),
            ("Holding", is_held(state, o), a),
            ("IsWet", is_wet(state, o), a),
            ("IsDry", not is_wet(state, o), a),
            ("IsDirty", is_dirty(state, o), a),
            ("IsClean", not is_dirty(state, o), a),
        ]
        out += [f"{name}({args})" for name, ok, args in tests if ok]
    if gripper_open(state):
        out.append(f"GripperOpen({ROBOT}:robot)")
    if is_open(state):
        out.append(f"IsOpen({LID}:lid)")
    return sorted(out)


GOAL_TESTS = {"InBox": in_box, "InShelf": in_shelf, "IsBoxColor": is_box_color, "IsShelfColor": is_shelf_color}


def goal_holds(state, goal: Sequence[tuple]) -> bool:
    """Goal atoms are ``(predicate, obj, receptacle)``."""
    return all(GOAL_TESTS[g[0]](state, g[1]) for g in goal)


def goal_strings(goal: Sequence[tuple]) -> list[str]:
    return sorted(f"{g[0]}({g[1]}:obj, {g[2]}:{type_of(g[2])})" for g in goal)


# ----------------------------------------------------------------------------- transitions


def clip_action(action: Sequence[float]) -> tuple[float, ...]:
    if len(action) != 8:
        raise ValueError(f"a painting action has 8 values (x, y, z, grasp, pickplace, wash, dry, colour), got {len(action)}")
    out = []
    for v, lo, hi in zip(action, ACTION_LOW, ACTION_HIGH):
        v = f32(float(v))
        if math.isnan(v):
            raise ValueError("a painting action value is NaN")
        out.append(min(max(v, lo), hi))
    return tuple(out)


def _obj_at(state, x: float, y: float, z: float) -> str | None:
    found = None
    for o in objs_of(state):
        s = state[o]
        if close32(x, s["pose_x"]) and close32(y, s["pose_y"]) and close32(z, s["pose_z"]):
            found = o  # the last match wins
    return found


def operation(state, a: Sequence[float]) -> str:
    """Which transition an (already float32) action goes to: the smallest affinity, first on ties."""
    wash = 0.0 if a[5] > 0.5 else abs(a[5] - 0.5)
    dry = 0.0 if a[6] > 0.5 else abs(a[6] - 0.5)
    paint = min(abs(sub32(a[7], state[BOX]["color"])), abs(sub32(a[7], state[SHELF]["color"])))
    affinities = [(abs(1 - a[4]), "pick"), (wash, "wash"), (dry, "dry"), (paint, "paint"), (abs(-1 - a[4]), "place")]
    return min(affinities, key=lambda item: item[0])[1]


def step(state, action: Sequence[float]) -> State:
    """The next state (a new dict). Raises :class:`EnvironmentFailure` on a place into the closed box."""
    a = clip_action(action)
    nxt = copy_state(state)
    op = operation(state, a)
    x, y, z, grasp = a[:4]
    held = held_obj(state)
    if op == "pick":
        if BOX_LB < y < BOX_UB:
            nxt[LID]["is_open"] = 1.0
            return nxt
        if held is not None or not TABLE_LB < y < TABLE_UB:
            return nxt
        if SIDE_GRASP_THRESH < grasp < TOP_GRASP_THRESH:
            return nxt
        target = _obj_at(state, x, y, z)
        if target is None:
            return nxt
        nxt[ROBOT]["fingers"] = 0.0
        nxt[target].update(grasp=grasp, held=1.0)
        return nxt
    if held is None:
        return nxt
    if op == "wash":
        nxt[held].update(wetness=a[5], dirtiness=max(sub32(state[held]["dirtiness"], a[5]), 0.0))
    elif op == "dry":
        nxt[held]["wetness"] = f32(max(1.0 - a[6], 0.0))
    elif op == "paint":
        if state[held]["dirtiness"] > DIRTINESS_TOL or state[held]["wetness"] > WETNESS_TOL:
            return nxt
        nxt[held]["color"] = a[7]
    else:
        if TABLE_LB < y < TABLE_UB:
            receptacle = "table"
        elif SHELF_LB < y < SHELF_UB:
            receptacle = "shelf"
        elif BOX_LB < y < BOX_UB:
            receptacle = "box"
        else:
            return nxt
        if receptacle == "box" and state[LID]["is_open"] < 0.5:
            raise EnvironmentFailure("Box lid is closed.")
        top = state[held]["grasp"] > TOP_GRASP_THRESH
        if receptacle == "shelf" and top or receptacle == "box" and not top:
            return nxt
        collider = _obj_at(state, x, y, z)
        if receptacle == "table" and collider is not None and collider != held:
            return nxt
        nxt[ROBOT]["fingers"] = 1.0
        nxt[held].update(pose_x=x, pose_y=y, grasp=0.5, held=0.0)
    return nxt


# ----------------------------------------------------------------------------- task generation


def _sample_obj_y(existing: list[float], rng: np.random.Generator) -> float:
    while True:
        y = float(rng.uniform(TABLE_LB, TABLE_UB))
        if all(abs(y - oy) > 3.5 * OBJ_RADIUS for oy in existing):
            return y


def generate_tasks(seed: int, num_tasks: int, num_objs: Sequence[int]) -> list[tuple[State, list[tuple]]]:
    """``num_tasks`` tasks drawn one after another from ``default_rng(seed)``.

    Test tasks of upstream seed S use ``seed = S + 10000`` and 3/4 objects in turn;
    train tasks use ``seed = S`` and 2/3 objects.
    """
    return generate_tasks_from(np.random.default_rng(seed), num_tasks, num_objs)


def generate_tasks_from(rng: np.random.Generator, num_tasks: int, num_objs: Sequence[int]) -> list[tuple[State, list[tuple]]]:
    """``num_tasks`` tasks drawn one after another from ``rng``."""
    tasks = []
    for i in range(num_tasks):
        n = num_objs[i % len(num_objs)]
        state: State = {}
        robot_y = f32(rng.uniform(TABLE_LB, TABLE_UB))
        state[ROBOT] = dict(pose_x=f32(ROBOT_X), pose_y=robot_y, fingers=1.0)
        c1 = float(rng.uniform(0.2, 0.4))
        c2 = float(rng.uniform(0.6, 1.0))
        if rng.choice(2):
            box_c, shelf_c = c1, c2
        else:
            shelf_c, box_c = c1, c2
        lid = float(int(rng.uniform() < LID_OPEN_PROB))
        state[BOX] = dict(pose_x=f32(BOX_X), pose_y=f32(BOX_Y), color=f32(box_c))
        state[LID] = dict(is_open=lid)
        state[SHELF] = dict(pose_x=f32(SHELF_X), pose_y=f32(SHELF_Y), color=f32(shelf_c))
        ys: list[float] = []
        goal: list[tuple] = []
        names = []
        for j in range(n):
            name = f"obj{j}"
            names.append(name)
            y = _sample_obj_y(ys, rng)
            ys.append(y)
            kind = int(rng.choice(3))
            wet = dirt = 0.0
            if kind == 0:
                dirt = float(rng.uniform(0.5, 1.0))
            elif kind == 1:
                wet = float(rng.uniform(0.5, 1.0))
            state[name] = dict(pose_x=f32(OBJ_X), pose_y=f32(y), pose_z=f32(OBJ_Z), dirtiness=f32(dirt), wetness=f32(wet), color=0.0, grasp=0.5, held=0.0)
            if j == n - 1:
                goal += [("InBox", name, BOX), ("IsBoxColor", name, BOX)]
            else:
                goal += [("InShelf", name, SHELF), ("IsShelfColor", name, SHELF)]
        if rng.uniform() < INITIAL_HOLDING_PROB:
            g = float(rng.choice([0.0, 1.0]))
            target = names[int(rng.choice(n))]
            state[ROBOT]["fingers"] = 0.0
            state[target].update(grasp=g, held=1.0, pose_y=state[ROBOT]["pose_y"])
        tasks.append((dict(sorted(state.items())), sorted(goal)))
    return tasks
