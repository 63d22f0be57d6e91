"""Cover task generation, in upstream's draw order (see the fixtures README).

Per task: block poses (rejection-sampled ``uniform(w/2, 1 - w/2)`` against earlier blocks,
overlap factor 0.5), then target poses (against every object placed so far, factor 1.5),
then one ``uniform()`` for the initial holding (p = 0.75), then ``choice(2)`` for the block.
Task i gets goal i mod 3: {Covers(block0, target0)}, {Covers(block1, target1)}, both.
Train and test tasks are drawn the same way (from different generators).
"""

from __future__ import annotations

import numpy as np

from ..common import GroundAtom, ObjectState, State, Task
from .predicates import BLOCK, ROBOT, ROBOT_NAME, TARGET

BLOCK_WIDTHS = (0.1, 0.07)
TARGET_WIDTHS = (0.05, 0.03)
INITIAL_HOLDING_PROB = 0.75
WORKSPACE_X = 1.35
WORKSPACE_Z = 0.65
INITIAL_HAND = 0.5


def any_intersection(pose: float, width: float, placed: list[tuple[str, str, float, float]], block_only: bool = False, larger_gap: bool = False, excluded: str | None = None) -> bool:
    """Whether an object at ``pose`` of ``width`` overlaps one of ``placed`` ((name, type, width, pose), in order)."""
    mult = 1.5 if larger_gap else 0.5
    for name, typ, w, p in placed:
        if (block_only and typ != "block") or name == excluded:
            continue
        if abs(p - pose) <= (width + w) * mult:
            return True
    return False


def goals() -> list[tuple[GroundAtom, ...]]:
    c = lambda i: GroundAtom("Covers", ((f"block{i}", "block"), (f"target{i}", "target")))  # noqa: E731
    return [(c(0),), (c(1),), (c(0), c(1))]


def initial_state(rng: np.random.Generator) -> State:
    placed: list[tuple[str, str, float, float]] = []
    for i, w in enumerate(BLOCK_WIDTHS):
        while True:
            pose = rng.uniform(w / 2, 1.0 - w / 2)
            if not any_intersection(pose, w, placed):
                break
        placed.append((f"block{i}", "block", w, pose))
    for i, w in enumerate(TARGET_WIDTHS):
        while True:
            pose = rng.uniform(w / 2, 1.0 - w / 2)
            if not any_intersection(pose, w, placed, larger_gap=True):
                break
        placed.append((f"target{i}", "target", w, pose))
    hand = INITIAL_HAND
    grasps = {f"block{i}": -1.0 for i in range(len(BLOCK_WIDTHS))}
    if rng.uniform() < INITIAL_HOLDING_PROB:
        i = int(rng.choice(len(BLOCK_WIDTHS)))
        pose = placed[i][3]
        hand = pose
        grasps[f"block{i}"] = pose - pose
    objs = []
    for name, typ, w, p in placed:
        if typ == "block":
            objs.append(ObjectState(name, BLOCK, "float64", (1.0, 0.0, w, p, grasps[name])))
        else:
            objs.append(ObjectState(name, TARGET, "float64", (0.0, 1.0, w, p)))
    objs.append(ObjectState(ROBOT_NAME, ROBOT, "float64", (hand, WORKSPACE_X, WORKSPACE_Z)))
    return State(tuple(objs))


def generate_tasks(rng: np.random.Generator, num: int) -> list[Task]:
    gs = goals()
    return [Task(initial_state(rng), gs[i % len(gs)]) for i in range(num)]
