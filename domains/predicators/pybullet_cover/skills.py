"""pybullet_cover's one primitive, a Cartesian controller over the Panda's joints.

``move_tool(Y, Z, F)``: move the tool point toward cover coordinate Y / 10^6 (world
y = 0.4 + 0.7 Y) and world height Z / 10^6 m, at x = 1.35, hand down, with finger target
F / 10^6 m (0.04 open, 0.03 closed). Each step goes at most ``MAX_STEP`` (0.05 m, upstream's
``pybullet_max_vel_norm``) toward the target: the waypoint's joints come from pybullet's
IK seeded with the current joints, and the action is those 9 joint targets as float32,
clipped to the Panda's limits. The KB decides where to go (its target functions); this
only turns the point into joint targets.
"""

from __future__ import annotations

import math

import numpy as np

from kintsugi.domain import PrimitiveCall
from kintsugi.errors import DomainError

from ..common import ActionSpace, State
from . import sim

PRIMITIVES = {"move_tool": 3}
MAX_STEP = 0.05


def action(calls: tuple[PrimitiveCall, ...], state: State, space: ActionSpace, scale: int, kin: "sim.Kinematics") -> np.ndarray:
    if len(calls) != 1 or calls[0].name != "move_tool":
        raise DomainError(f"pybullet_cover: one move_tool call per step expected, got {[c.render() for c in calls]}")
    y_norm, z, f = (v / scale for v in calls[0].args)
    joints = state.extra_value("simulator_state")
    if joints is None or len(joints) != 9:
        raise DomainError("pybullet_cover: the state carries no joint positions")
    cur, _ = kin.tool_pose(joints)
    goal = (sim.WORKSPACE_X, sim.to_world_y(y_norm), z)
    d = [g - c for g, c in zip(goal, cur)]
    n = math.sqrt(sum(v * v for v in d))
    if n > MAX_STEP:
        d = [v * MAX_STEP / n for v in d]
    waypoint = [c + v for c, v in zip(cur, d)]
    q = kin.inverse(waypoint, list(joints))
    f = min(max(f, sim.JOINT_LOW[7]), sim.JOINT_HIGH[7])
    return space.clip(q[:7] + [f, f])
