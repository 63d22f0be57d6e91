"""Peer baseline: a plain-Python scripted policy with hand-coded phases.

Same environments, seeds, horizon, controllers (:mod:`.skills`) and success signal
(``env._check_success()`` after any step) as the KB policy; it reads the observation
dict only, through the same named fields. Written independently of the KB: its phases
and numbers are this file's own. Tasks without a script here (ToolHang) hold still.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Iterator

import numpy as np

from kintsugi.domain import EpisodeSpec, PrimitiveCall

from .env import seeded_reset
from .observation import entities
from .skills import Controller, quat_matrix, yaw_deg
from .tasks import HORIZON

Calls = list[PrimitiveCall]
Policy = Iterator[Calls]

PEG = {"square_nut": (230.0, 100.0), "round_nut": (230.0, -100.0)}
#: centres of the four target bins (mm), after PickPlace's layout (bin2 at (100, 280), 390 x 490)
BIN = {"milk": (-46.0, 96.0), "bread": (198.0, 96.0), "cereal": (-46.0, 402.0), "can": (198.0, 402.0)}
#: where the scripted policy puts each object: inside its bin, on the side nearest the robot
DROP = {"milk": (-46.0, 90.0, 885.0), "bread": (140.0, 90.0, 845.0), "cereal": (-46.0, 400.0, 897.0), "can": (140.0, 335.0, 860.0)}
#: the heading a held object is turned to while carried (its handle toward the robot), or None
CARRY_HEADING = {"square_nut": 180.0, "round_nut": 180.0}
#: grasp: (offset along the object's x axis mm, z offset mm, yaw offset deg, yaw symmetry)
GRASP = {
    "cube": (0, 0, 0, 90),
    "cube_a": (0, 0, 0, 90),
    "square_nut": (54, 0, 0, 180),
    "round_nut": (60, 0, 0, 180),
    "can": (0, 0, 0, 0),
    "milk": (0, 45, 0, 90),
    "bread": (0, 15, 0, 90),
    "cereal": (0, 60, 0, 180),
}


def mm(v) -> np.ndarray:
    return np.asarray(v, dtype=float) * 1000.0


def move(p, gain: int = 10) -> PrimitiveCall:
    return PrimitiveCall("move_to", (int(round(p[0])), int(round(p[1])), int(round(p[2])), gain))


def grip(e: int) -> PrimitiveCall:
    return PrimitiveCall("grip", (e,))


class Scripted:
    def __init__(self, task: str):
        self.task = task
        self.obs: dict = {}

    def hand(self) -> np.ndarray:
        return mm(self.obs["robot0_eef_pos"])

    def pos(self, name: str) -> np.ndarray:
        key, _ = entities(self.obs)[name]
        return mm(self.obs[key])

    def yaw(self, name: str) -> float:
        _, q = entities(self.obs)[name]
        return yaw_deg(quat_matrix(self.obs[q])) if q else 0.0

    def gap(self) -> float:
        g = self.obs["robot0_gripper_qpos"]
        return (float(g[0]) - float(g[1])) * 1000.0

    def grip_point(self, name: str) -> np.ndarray:
        off, dz, _, _ = GRASP[name]
        p = self.pos(name)
        y = math.radians(self.yaw(name))
        return p + np.array([off * math.cos(y), off * math.sin(y), dz])

    # ------------------------------------------------------------ phases
    def pick_place(self, name: str, goal: Callable[[], np.ndarray], carry_z: float, place_dz: float, hover: float = 80.0) -> Policy:
        _, _, yoff, sym = GRASP[name]
        turn = [PrimitiveCall("rotate_to_yaw", (int(round(self.yaw(name) + yoff)), sym))] if sym else []
        for _ in range(120):  # hover over the grip point, turned
            g = self.grip_point(name)
            if np.linalg.norm(self.hand()[:2] - g[:2]) < 6 and abs(self.hand()[2] - g[2] - hover) < 20:
                break
            yield [move(g + [0, 0, hover]), *turn, grip(-100)]
        last = None
        for i in range(60):  # come down (until level, or no longer descending)
            g = self.grip_point(name)
            z = self.hand()[2]
            if abs(z - g[2]) < 6 or (i % 5 == 0 and last is not None and last - z < 2):
                break
            if i % 5 == 0:
                last = z
            yield [move(g), grip(-100)]
        for _ in range(10):  # close
            yield [move(self.grip_point(name)), grip(100)]
        head = CARRY_HEADING.get(name)
        h0 = self.hand()
        for _ in range(100):  # lift (turning the object to its carry heading, if it has one)
            h = self.hand()
            turn, err = [], 0.0
            if head is not None:
                err = (head - self.yaw(name) + 180) % 360 - 180
                hy = yaw_deg(quat_matrix(self.obs["robot0_eef_quat"]))
                turn = [PrimitiveCall("rotate_to_yaw", (int(round(hy + err)), 360))]
            if h[2] >= carry_z - 10 and abs(err) < 8:
                break
            yield [move([h0[0], h0[1], carry_z]), *turn, grip(100)]
        for _ in range(150):  # transport: the object over its goal
            off = self.hand() - self.pos(name)
            t = goal()
            if np.linalg.norm(self.pos(name)[:2] - t[:2]) < 6:
                break
            yield [move([t[0] + off[0], t[1] + off[1], carry_z]), grip(100)]
        for _ in range(80):  # lower
            off = self.hand() - self.pos(name)
            t = goal()
            if self.pos(name)[2] <= t[2] + place_dz + 5:
                break
            yield [move(t + off + [0, 0, place_dz]), grip(100)]
        for _ in range(8):
            yield [PrimitiveCall("hold", ()), grip(-100)]
        h = self.hand()
        for _ in range(30):
            yield [move([h[0], h[1], h[2] + 120]), grip(-100)]

    def latch(self) -> float:
        v = self.obs["handle_qpos"]
        return math.degrees(float(np.ravel(v)[0]))

    def door(self) -> Policy:
        # the lever sticks out of the door toward the robot (-x), 10 cm proud of the panel
        # (+y); it turns down about an axis along y, and the door opens toward +y
        turn = [PrimitiveCall("rotate_to_yaw", (0, 180))]
        for _ in range(80):  # over the lever's end
            h = self.pos("handle")
            if np.linalg.norm(self.hand()[:2] - h[:2]) < 25 and abs(self.hand()[2] - h[2] - 50) < 15:
                break
            yield [move(h + [0, 0, 50]), *turn, grip(100)]
        for _ in range(80):  # press it down a quarter turn with the closed fingers (unlatch)
            if self.latch() > 80:
                break
            yield [move(self.pos("handle") + [0, 0, -30]), *turn, grip(100)]
        for _ in range(10):  # open, either side of the lowered lever
            yield [move(self.pos("handle") + [0, 0, 0]), *turn, grip(-100)]
        for _ in range(12):
            yield [move(self.pos("handle")), *turn, grip(100)]
        while True:  # pull the door open, keeping the lever down
            yield [PrimitiveCall("push_along", (-150, 1000, -150, 100)), grip(100)]

    def policy(self) -> Policy:
        t = self.task
        if t == "door":
            yield from self.door()
        if t == "lift":
            yield from self.pick_place("cube", lambda: self.pos("cube") * [1, 1, 0] + [0, 0, 900], 900, 0)
        elif t == "stack":
            yield from self.pick_place("cube_a", lambda: self.pos("cube_b") + [0, 0, 45], 900, 0)
        elif t.startswith("nut_assembly"):
            for name in ("square_nut", "round_nut"):
                if name in entities(self.obs):
                    yield from self.pick_place(name, lambda n=name: np.array([*PEG[n], 860.0]), 1010, 0)
        elif t.startswith("pick_place"):
            for name in ("milk", "bread", "cereal", "can"):
                if name in entities(self.obs):
                    yield from self.pick_place(name, lambda n=name: np.array(DROP[n]), 1000, 0)
        while True:
            yield [PrimitiveCall("hold", ())]


def scripted(spec: EpisodeSpec) -> dict:
    t0 = time.perf_counter()
    task = str(spec.params.get("task", spec.family))
    env, obs = seeded_reset(task, int(spec.seed or 0))
    ctl = Controller(has_gripper=task != "wipe")
    ctl.reset(obs["robot0_eef_quat"])
    me = Scripted(task)
    me.obs = obs
    plan = me.policy()
    success, steps = False, 0
    for _ in range(min(spec.horizon, HORIZON)):
        calls = next(plan)
        obs, _r, _d, _i = env.step(ctl.action(calls, obs))
        me.obs = obs
        steps += 1
        if env._check_success():
            success = True
            break
    return {"episode_id": spec.episode_id, "family": spec.family, "success": success, "steps": steps, "wall_s": time.perf_counter() - t0}
