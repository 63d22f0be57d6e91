"""pybullet_cover: the cover tasks executed by a simulated Panda (:mod:`.sim`).

The tasks, types and predicates are cover's (:mod:`..cover`), plus each initial state's
``simulator_state`` (the 9 joint positions of upstream's robot reset). The action is 9
float32 joint targets; a step whose commanded tool height is below (0.2325 + 0.65) / 2 and
whose hand is in no cover hand region is a no-op (upstream's check). Observations are
float32, read back from the simulator. There is no pure transition (upstream has no
``simulate()`` for this env either): the environment steps PyBullet.
"""

from __future__ import annotations

import numpy as np

from kintsugi.domain import PrimitiveCall

from ..base import PredicatorsEnv
from ..common import ActionSpace, State, Task
from ..cover.env import CoverModel, hand_regions
from . import sim, skills


class PyBulletCoverModel(CoverModel):
    name = "pybullet_cover"
    action_space = ActionSpace(sim.JOINT_LOW, sim.JOINT_HIGH)
    primitives = skills.PRIMITIVES

    def generate_tasks(self, rng: np.random.Generator, num: int, split: str) -> list[Task]:
        kin = sim.world().kin
        out = []
        for task in super().generate_tasks(rng, num, split):
            s = task.init
            held = any(s.get(b, "grasp") != -1 for b in s.names("block"))
            q = kin.reset_joints(float(s.get("robby", "hand")), held)
            out.append(Task(s.with_extra(simulator_state=[float(v) for v in q]), task.goal))
        return out

    def transition(self, state: State, action: np.ndarray) -> State:
        raise NotImplementedError("pybullet_cover has no pure transition; the environment steps PyBullet")

    def action_from_calls(self, calls: tuple[PrimitiveCall, ...], state: State) -> np.ndarray:
        return skills.action(calls, state, self.action_space, self.scale, sim.world().kin)

    def s0_facts(self, state: State, goal) -> tuple[tuple, ...]:
        facts = list(super().s0_facts(state, goal))
        joints = state.extra_value("simulator_state")
        if joints is not None:
            facts.append(("fingers", self.scaled(joints[7])))
        return tuple(facts)


class PyBulletCoverEnv(PredicatorsEnv):
    """One episode in the process's PyBullet scene."""

    def reset_state(self) -> State:
        return sim.world().reset(self.task.init)

    def step_state(self, state: State, calls: tuple[PrimitiveCall, ...]) -> State:
        self.model.check_calls(calls)
        action = self.model.check_action(self.model.action_from_calls(calls, state))
        return sim.world().step(action, hand_regions(state))
