"""Predicators `blocks`: task generation, predicates and the transition function.

A re-implementation from the environment's specification (upstream Predicators,
commit 5bd3f5bd; ``../shared/data/predicators/README.md`` lists the details that
matter). Pure Python over plain feature dictionaries; NumPy is used only for the
random generator (``numpy.random.default_rng``) so that draws are the upstream ones.

Numbers follow upstream's dtypes: blocks are float64, the robot is float32. Every
value is held as a Python float; values upstream keeps as float32 are rounded with
:func:`f32` where upstream stores them, and arithmetic is done in float64 wherever
NumPy 1.x (the upstream version) promotes a float32 scalar with a Python number.

State: ``{object name: {feature: float}}``; blocks are ``block0 .. blockN-1`` and the
robot is ``robby``. Objects are visited in sorted-name order wherever the first match wins.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

BLOCK_FEATURES = ("pose_x", "pose_y", "pose_z", "held", "color_r", "color_g", "color_b")
ROBOT_FEATURES = ("pose_x", "pose_y", "pose_z", "fingers")
ROBOT = "robby"

TABLE_HEIGHT = 0.2
X_LB, X_UB = 1.325, 1.375
Y_LB, Y_UB = 0.4, 1.1
PICK_Z = 0.7
ROBOT_INIT = ((X_LB + X_UB) / 2, (Y_LB + Y_UB) / 2, PICK_Z)
HELD_TOL = 0.5
PICK_TOL = 0.0001
ON_TOL = 0.01
COLLISION_PADDING = 2.0
BLOCK_SIZE = 0.045
NUM_BLOCKS_TRAIN = (3, 4)
NUM_BLOCKS_TEST = (5, 6)
NEW_PILE_PROB = 0.2
RTOL = 1e-5  # numpy.allclose's default relative tolerance

State = dict[str, dict[str, float]]


def f32(v: float) -> float:
    """The float32 value nearest to ``v`` (round half to even), as a Python float."""
    return float(np.float32(v))


ACTION_LOW = (f32(X_LB), f32(Y_LB), 0.0, 0.0)
ACTION_HIGH = (f32(X_UB), f32(Y_UB), 10.0, 1.0)


def blocks_of(state: Mapping[str, Mapping[str, float]]) -> list[str]:
    return sorted(n for n in state if n != ROBOT)


def copy_state(state: Mapping[str, Mapping[str, float]]) -> State:
    return {n: dict(f) for n, f in state.items()}


def _close(a: float, b: float, atol: float) -> bool:
    """One coordinate of ``numpy.allclose(a, b, atol=atol)`` in float64."""
    return abs(a - b) <= atol + RTOL * abs(b)


# ----------------------------------------------------------------------------- predicates


def on(state, a: str, b: str) -> bool:
    sa, sb = state[a], state[b]
    if sa["held"] >= HELD_TOL or sb["held"] >= HELD_TOL:
        return False
    return (
        _close(sa["pose_x"], sb["pose_x"], ON_TOL)
        and _close(sa["pose_y"], sb["pose_y"], ON_TOL)
        and _close(sa["pose_z"], sb["pose_z"] + BLOCK_SIZE, ON_TOL)
    )


def on_table(state, b: str) -> bool:
    z = state[b]["pose_z"]
    desired = TABLE_HEIGHT + BLOCK_SIZE * 0.5
    return state[b]["held"] < HELD_TOL and desired - ON_TOL < z < desired + ON_TOL


def gripper_open(state) -> bool:
    return state[ROBOT]["fingers"] == 1.0


def held_block(state) -> str | None:
    for b in blocks_of(state):
        if state[b]["held"] >= HELD_TOL:
            return b
    return None


def holding(state, b: str) -> bool:
    return held_block(state) == b


def clear(state, b: str) -> bool:
    if holding(state, b):
        return False
    return not any(on(state, other, b) for other in blocks_of(state))


def atoms(state) -> list[str]:
    """Every ground atom that holds, as the fixtures print them, sorted."""
    blocks = blocks_of(state)
    out = []
    for a in blocks:
        for b in blocks:
            if on(state, a, b):
                out.append(f"On({a}:block, {b}:block)")
        if on_table(state, a):
            out.append(f"OnTable({a}:block)")
        if holding(state, a):
            out.append(f"Holding({a}:block)")
        if clear(state, a):
            out.append(f"Clear({a}:block)")
    if gripper_open(state):
        out.append(f"GripperOpen({ROBOT}:robot)")
    return sorted(out)


def goal_holds(state, goal: Sequence[tuple]) -> bool:
    """Goal atoms are ``("On", a, b)`` and ``("OnTable", b)``."""
    for atom in goal:
        if atom[0] == "On" and not on(state, atom[1], atom[2]):
            return False
        if atom[0] == "OnTable" and not on_table(state, atom[1]):
            return False
    return True


def goal_strings(goal: Sequence[tuple]) -> list[str]:
    return sorted(f"On({g[1]}:block, {g[2]}:block)" if g[0] == "On" else f"OnTable({g[1]}:block)" for g in goal)


# ----------------------------------------------------------------------------- transitions


def clip_action(action: Sequence[float]) -> tuple[float, float, float, float]:
    """The float32 action inside the action space (upstream asserts it is inside)."""
    if len(action) != 4:
        raise ValueError(f"a blocks action has 4 values (x, y, z, fingers), got {len(action)}")
    out = []
    for v, lo, hi in zip(action, ACTION_LOW, ACTION_HIGH):
        v = f32(float(v))
        if math.isnan(v):
            raise ValueError("a blocks action value is NaN")
        out.append(min(max(v, lo), hi))
    return tuple(out)  # type: ignore[return-value]


def _block_at(state, x: float, y: float, z: float) -> str | None:
    best, best_d = None, math.inf
    for b in blocks_of(state):
        s = state[b]
        if _close(x, s["pose_x"], PICK_TOL) and _close(y, s["pose_y"], PICK_TOL) and _close(z, s["pose_z"], PICK_TOL):
            d = math.sqrt((x - s["pose_x"]) ** 2 + (y - s["pose_y"]) ** 2 + (z - s["pose_z"]) ** 2)
            if d < best_d:
                best, best_d = b, d
    return best


def _highest_below(state, x: float, y: float, z: float) -> str | None:
    best, best_z = None, -math.inf
    for b in blocks_of(state):
        s = state[b]
        if _close(x, s["pose_x"], PICK_TOL) and _close(y, s["pose_y"], PICK_TOL) and s["pose_z"] < z - PICK_TOL:
            if s["pose_z"] > best_z:
                best, best_z = b, s["pose_z"]
    return best


def table_xy_is_clear(x: float, y: float, xys) -> bool:
    pad = COLLISION_PADDING * BLOCK_SIZE
    if all(abs(x - ox) > pad for ox, _ in xys):
        return True
    return all(abs(y - oy) > pad for _, oy in xys)


def step(state, action: Sequence[float]) -> State:
    """The next state (a new dict). No-ops return an unchanged copy."""
    x, y, z, fingers = clip_action(action)
    nxt = copy_state(state)
    if fingers < 0.5:
        if not gripper_open(state):
            return nxt
        b = _block_at(state, x, y, z)
        if b is None or not clear(state, b):
            return nxt
        nxt[b].update(pose_x=x, pose_y=y, pose_z=PICK_Z, held=1.0)
        nxt[ROBOT]["fingers"] = 0.0
        return nxt
    if gripper_open(state):
        return nxt
    held = held_block(state)
    if held is None:  # closed fingers and nothing held: not reachable from a task state
        return nxt
    if z < TABLE_HEIGHT + BLOCK_SIZE:
        xys = {(state[b]["pose_x"], state[b]["pose_y"]) for b in blocks_of(state)}
        if not table_xy_is_clear(x, y, xys):
            return nxt
        nxt[held].update(pose_x=x, pose_y=y, pose_z=z, held=0.0)
        nxt[ROBOT]["fingers"] = 1.0
        return nxt
    other = _highest_below(state, x, y, z)
    if other is None or other == held or not clear(state, other):
        return nxt
    o = state[other]
    nxt[held].update(pose_x=o["pose_x"], pose_y=o["pose_y"], pose_z=o["pose_z"] + BLOCK_SIZE, held=0.0)
    nxt[ROBOT]["fingers"] = 1.0
    return nxt


# ----------------------------------------------------------------------------- task generation


def _sample_piles(n: int, rng: np.random.Generator) -> list[list[int]]:
    piles: list[list[int]] = []
    for i in range(n):
        if i == 0 or rng.uniform() < NEW_PILE_PROB:
            piles.append([])
        piles[-1].append(i)
    return piles


def _sample_pile_xy(rng: np.random.Generator, existing: set) -> tuple[float, float]:
    while True:
        x = float(rng.uniform(X_LB, X_UB))
        y = float(rng.uniform(Y_LB, Y_UB))
        if table_xy_is_clear(x, y, existing):
            return x, y


def _state_from_piles(piles: list[list[int]], rng: np.random.Generator) -> State:
    xy: dict[int, tuple[float, float]] = {}
    for i in range(len(piles)):
        xy[i] = _sample_pile_xy(rng, set(xy.values()))
    state: State = {}
    for i, pile in enumerate(piles):
        for j, b in enumerate(pile):
            x, y = xy[i]
            z = TABLE_HEIGHT + BLOCK_SIZE * (0.5 + j)
            r, g, bl = (float(v) for v in rng.uniform(size=3))
            state[f"block{b}"] = dict(pose_x=x, pose_y=y, pose_z=z, held=0.0, color_r=r, color_g=g, color_b=bl)
    rx, ry, rz = ROBOT_INIT
    state[ROBOT] = dict(pose_x=f32(rx), pose_y=f32(ry), pose_z=f32(rz), fingers=1.0)
    return dict(sorted(state.items()))


def _goal_from_piles(n: int, piles: list[list[int]], rng: np.random.Generator) -> list[tuple]:
    while True:
        goal_piles = _sample_piles(n, rng)
        if goal_piles != piles:
            break
    goal: list[tuple] = []
    for pile in goal_piles:
        goal.append(("OnTable", f"block{pile[0]}"))
        for upper, lower in zip(pile[1:], pile[:-1]):
            goal.append(("On", f"block{upper}", f"block{lower}"))
    return sorted(set(goal))


def generate_tasks(seed: int, num_tasks: int, num_blocks: Sequence[int]) -> list[tuple[State, list[tuple]]]:
    """``num_tasks`` tasks drawn one after another from ``default_rng(seed)``.

    Test tasks of upstream seed S use ``seed = S + 10000`` and 5-6 blocks; train
    tasks use ``seed = S`` and 3-4 blocks.
    """
    return generate_tasks_from(np.random.default_rng(seed), num_tasks, num_blocks)


def generate_tasks_from(rng: np.random.Generator, num_tasks: int, num_blocks: Sequence[int]) -> list[tuple[State, list[tuple]]]:
    """``num_tasks`` tasks drawn one after another from ``rng``."""
    tasks = []
    for _ in range(num_tasks):
        n = int(rng.choice(list(num_blocks)))
        piles = _sample_piles(n, rng)
        init = _state_from_piles(piles, rng)
        while True:
            goal = _goal_from_piles(n, piles, rng)
            if not goal_holds(init, goal):
                break
        tasks.append((init, goal))
    return tasks
