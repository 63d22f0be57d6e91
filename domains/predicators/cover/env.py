"""Cover (upstream ``CoverEnv``) as a pure model: a line with blocks of widths 0.1 and 0.07
and targets of widths 0.05 and 0.03; one float32 action in [0, 1], the hand position.

Dynamics (everything float64, as upstream):

* hand regions: each block's full extent (its stored pose, even while held) and the
  central fifth of each target; an action outside every region is a no-op;
* pick: nothing held and the action on an unheld block's extent -> grasp = action - pose,
  the hand moves to the action;
* place: a block held and the action over no unheld block -> new pose = action - grasp,
  refused if it overlaps another block (|d| <= (w + w')/2) or unless the action lies in
  some target's full extent; on success the hand moves and the grasp becomes -1.
"""

from __future__ import annotations

import numpy as np

from kintsugi.errors import DomainError

from ..common import ActionSpace, EnvModel, State, Task
from . import skills, tasks
from .predicates import BLOCK, GOAL_PREDICATES, PREDICATES, ROBOT, ROBOT_NAME, TARGET


def hand_regions(state: State) -> list[tuple[float, float]]:
    regions = []
    for b in state.names("block"):
        p, w = state.get(b, "pose"), state.get(b, "width")
        regions.append((p - w / 2, p + w / 2))
    for t in state.names("target"):
        p, w = state.get(t, "pose"), state.get(t, "width")
        regions.append((p - w / 10, p + w / 10))
    return regions


class CoverModel(EnvModel):
    name = "cover"
    types = (BLOCK, ROBOT, TARGET)
    predicates = PREDICATES
    goal_predicates = GOAL_PREDICATES
    action_space = ActionSpace((0.0,), (1.0,))
    primitive_actions = skills.PRIMITIVE_ACTIONS
    primitives = skills.PRIMITIVES
    scale = 10**6

    def generate_tasks(self, rng: np.random.Generator, num: int, split: str) -> list[Task]:
        return tasks.generate_tasks(rng, num)

    def transition(self, state: State, action: np.ndarray) -> State:
        self.check_action(action)
        pose = action.item()
        if not any(lb <= pose <= ub for lb, ub in hand_regions(state)):
            return state
        held = above = None
        for b in state.names("block"):
            g = state.get(b, "grasp")
            if g != -1:
                if held is not None:
                    raise DomainError("cover: two blocks held at once")
                held = b
            p, w = state.get(b, "pose"), state.get(b, "width")
            if g == -1 and p - w / 2 <= pose <= p + w / 2:
                if above is not None:
                    raise DomainError("cover: the hand is above two blocks at once")
                above = b
        if held is None and above is not None:
            return state.set(ROBOT_NAME, hand=pose).set(above, grasp=pose - state.get(above, "pose"))
        if held is not None and above is None:
            new_pose = pose - state.get(held, "grasp")
            blocks = [(b, "block", state.get(b, "width"), state.get(b, "pose")) for b in state.names("block")]
            if tasks.any_intersection(new_pose, state.get(held, "width"), blocks, block_only=True, excluded=held):
                return state
            if any(state.get(t, "pose") - state.get(t, "width") / 2 <= pose <= state.get(t, "pose") + state.get(t, "width") / 2 for t in state.names("target")):
                return state.set(ROBOT_NAME, hand=pose).set(held, pose=new_pose, grasp=-1.0)
        return state
