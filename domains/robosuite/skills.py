"""The adapter's continuous controllers: ground skill calls -> one robosuite action.

The KB decides which skill runs and with which target (integer millimetres and degrees,
computed by its ``target`` entries); these primitives only turn that into the 7-dim
action of robosuite's BASIC composite controller for the Panda (OSC_POSE arm in delta
mode, world-aligned base frame, plus the gripper): ``[dx, dy, dz, rx, ry, rz, g]`` in
[-1, 1], where 1 is 5 cm / 0.5 rad of goal motion per step and ``g`` = +1 closes. Wipe's
Panda carries a wiping tool instead of fingers, so its action has no gripper entry.

The controllers close the loop on the *exact* end-effector pose of the latest observation
(they are the low-level substrate; the KB sees the quantized one). The gripper always
points down; its yaw (the direction of the hand's x axis in the table plane) is held at
the last ``rotate_to_yaw`` target, initially the yaw at reset.

Primitives (declared in ``contract.kb``):

``move_to(X, Y, Z, G)``
    proportional move to (X, Y, Z) mm with gain G: ``d = clip(G * error_m, -1, 1)``.
``push_along(DX, DY, DZ, S)``
    constant velocity along the direction (DX, DY, DZ) at S percent of full speed.
``rotate_to_yaw(D, S)``
    turn the hand about the vertical to the yaw nearest to D degrees among D + k*S
    (S = 360 for an asymmetric grasp, 180 for a two-finger grasp of a bar, 90 for a
    cube); the target is latched.
``hold()``
    no translation.
``grip(E)``
    finger effort in percent, -100 opens, 100 closes; latched (open at reset).
"""

from __future__ import annotations

import math
from typing import Iterable, Mapping, Sequence

import numpy as np

from kintsugi.domain import PrimitiveCall
from kintsugi.errors import DomainError

PRIMITIVES = {"move_to": 4, "push_along": 4, "rotate_to_yaw": 2, "hold": 0, "grip": 1}

#: orientation gain: action per radian of error (1 = 0.5 rad of goal motion per step)
ROT_GAIN = 2.0
#: largest rotation action (faster turns drag the hand off its position target)
ROT_MAX = 0.6
#: the hand's yaw is about WRIST_ZERO - q7 (q7: the Panda's last joint, in the observation
#: dict); q7 stays within +-WRIST_LIMIT, so reachable yaws form one window of ~315 degrees
WRIST_ZERO = 48.0
WRIST_LIMIT = 157.0
#: the largest yaw step the controller asks for at once (the turn keeps its direction)
YAW_STEP = 30.0
#: the hand's x axis pointing along world x, its z axis pointing down
DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def quat_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a robosuite quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def yaw_deg(m: np.ndarray) -> float:
    """Direction of the frame's x axis in the table plane, degrees in (-180, 180]."""
    return math.degrees(math.atan2(m[1, 0], m[0, 0]))


def rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotvec(m: np.ndarray) -> np.ndarray:
    """Axis-angle vector of a rotation matrix."""
    cos = max(-1.0, min(1.0, (np.trace(m) - 1.0) / 2.0))
    angle = math.acos(cos)
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    s = np.linalg.norm(axis)
    if s < 1e-9:  # angle ~ pi: the axis is the eigenvector of eigenvalue 1
        w, v = np.linalg.eigh((m + m.T) / 2.0)
        axis = v[:, int(np.argmax(w))]
        return axis * angle
    return axis / s * angle


def unwrapped_yaw(yaw: float, q7: float | None) -> float:
    """The hand's yaw on the wrist's continuous scale (degrees), from its wrapped yaw and q7."""
    if q7 is None:
        return yaw
    est = WRIST_ZERO - math.degrees(q7)
    return yaw + 360.0 * round((est - yaw) / 360.0)


def nearest_yaw(current: float, target: float, symmetry: int) -> float:
    """Among target + k * symmetry, the yaw closest to current (unwrapped degrees) that the wrist reaches."""
    sym = float(symmetry) if symmetry > 0 else 360.0
    lo, hi = WRIST_ZERO - WRIST_LIMIT, WRIST_ZERO + WRIST_LIMIT
    base = target + sym * math.floor((current - target) / sym)
    cands = [base + k * sym for k in range(-3, 5)]
    ok = [c for c in cands if lo <= c <= hi] or cands
    return min(ok, key=lambda c: (abs(c - current), c))


class Controller:
    """Turns the ground calls of one decision into an action; holds the latched effort and yaw."""

    def __init__(self, has_gripper: bool = True) -> None:
        self.has_gripper = has_gripper
        self.effort = -1.0
        self.yaw: float | None = None

    def reset(self, eef_quat: Sequence[float] | None = None) -> None:
        self.effort = -1.0
        self.yaw = None  # the yaw at the first step (on the wrist's continuous scale)

    def action(self, calls: Iterable[PrimitiveCall], obs: Mapping[str, np.ndarray]) -> np.ndarray:
        hand = np.asarray(obs["robot0_eef_pos"], dtype=float)
        cur = quat_matrix(obs["robot0_eef_quat"])
        joints = obs.get("robot0_joint_pos")
        now = unwrapped_yaw(yaw_deg(cur), float(joints[6]) if joints is not None and len(joints) >= 7 else None)
        if self.yaw is None:
            self.yaw = now
        delta = np.zeros(3)
        for call in calls:
            arity = PRIMITIVES.get(call.name)
            if arity is None:
                raise DomainError(f"the robosuite adapter has no primitive {call.name!r} (has: {', '.join(PRIMITIVES)})")
            if len(call.args) != arity or not all(isinstance(a, int) and not isinstance(a, bool) for a in call.args):
                raise DomainError(f"primitive {call.name} takes {arity} integer argument(s), got {call.render()}")
            if call.name == "move_to":
                x, y, z, gain = call.args
                target = np.array([x, y, z], dtype=float) / 1000.0
                delta = np.clip(gain * (target - hand), -1.0, 1.0)
            elif call.name == "push_along":
                dx, dy, dz, speed = call.args
                norm = math.sqrt(dx * dx + dy * dy + dz * dz)
                delta = np.zeros(3) if norm == 0 else np.clip(np.array([dx, dy, dz], dtype=float) / norm * (speed / 100.0), -1.0, 1.0)
            elif call.name == "rotate_to_yaw":
                deg, sym = call.args
                self.yaw = nearest_yaw(now, float(deg), int(sym))
            elif call.name == "hold":
                delta = np.zeros(3)
            elif call.name == "grip":
                self.effort = float(np.clip(call.args[0] / 100.0, -1.0, 1.0))
        step = max(-YAW_STEP, min(YAW_STEP, self.yaw - now))
        want = rot_z(now + step) @ DOWN
        rot = np.clip(ROT_GAIN * rotvec(want @ cur.T), -ROT_MAX, ROT_MAX)
        parts = [delta, rot] + ([np.array([self.effort])] if self.has_gripper else [])
        return np.concatenate(parts).astype(np.float64)
