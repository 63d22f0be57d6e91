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
``orient_to(ZX, ZY, ZZ, XX, XY, XZ)``
    turn the hand to the frame whose z axis (the approach, from the palm out between the
    fingers) points along (ZX, ZY, ZZ) and whose x axis points along (XX, XY, XZ) (made
    perpendicular to z; the fingers open along y = z x x); world directions x1000. The
    target is latched (a later ``rotate_to_yaw`` returns to the pointing-down mode).
``level(VX, VY, VZ, TX, TY, TZ)``
    this step only: turn the hand by the smallest rotation that takes the direction
    (VX, VY, VZ) onto (TX, TY, TZ), e.g. a held object's observed axis onto the vertical,
    keeping the latched target's turn about (TX, TY, TZ) (closed loop on the object, not
    the hand, so a part that pivots in the fingers is still set straight).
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

PRIMITIVES = {"move_to": 4, "push_along": 4, "rotate_to_yaw": 2, "orient_to": 6, "level": 6, "hold": 0, "grip": 1}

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


def unit(v: Sequence[float]) -> np.ndarray | None:
    a = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(a))
    return None if n < 1e-9 else a / n


def hand_frame(z: Sequence[float], x: Sequence[float]) -> np.ndarray:
    """The rotation whose z column points along ``z`` and x column along ``x`` (made perpendicular)."""
    zz = unit(z)
    if zz is None:
        raise DomainError("orient_to needs a non-zero approach direction")
    xx = np.asarray(x, dtype=float) - zz * float(np.dot(x, zz))
    xx = unit(xx)
    if xx is None:
        raise DomainError("orient_to needs an x direction that is not along the approach")
    return np.stack([xx, np.cross(zz, xx), zz], axis=1)


def min_rotation(v: Sequence[float], t: Sequence[float]) -> np.ndarray:
    """Axis-angle vector of the smallest rotation taking direction ``v`` onto ``t``."""
    a, b = unit(v), unit(t)
    if a is None or b is None:
        return np.zeros(3)
    c = np.cross(a, b)
    s = float(np.linalg.norm(c))
    ang = math.atan2(s, float(np.dot(a, b)))
    if s < 1e-9:
        return np.zeros(3)
    return c / s * ang


class Controller:
    """Turns the ground calls of one decision into an action; holds the latched effort and yaw."""

    def __init__(self, has_gripper: bool = True) -> None:
        self.has_gripper = has_gripper
        self.effort = -1.0
        self.yaw: float | None = None
        self.frame: np.ndarray | None = None  # a latched orient_to target (None: pointing down at self.yaw)

    def reset(self, eef_quat: Sequence[float] | None = None) -> None:
        self.effort = -1.0
        self.yaw = None  # the yaw at the first step (on the wrist's continuous scale)
        self.frame = None

    def action(self, calls: Iterable[PrimitiveCall], obs: Mapping[str, np.ndarray]) -> np.ndarray:
        hand = np.asarray(obs["robot0_eef_pos"], dtype=float)
        cur = quat_matrix(obs["robot0_eef_quat"])
        joints = obs.get("robot0_joint_pos")
        now = unwrapped_yaw(yaw_deg(cur), float(joints[6]) if joints is not None and len(joints) >= 7 else None)
        if self.yaw is None:
            self.yaw = now
        delta = np.zeros(3)
        level = None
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
                self.frame = None
            elif call.name == "orient_to":
                self.frame = hand_frame(call.args[:3], call.args[3:])
            elif call.name == "level":
                level = (call.args[:3], call.args[3:])
            elif call.name == "hold":
                delta = np.zeros(3)
            elif call.name == "grip":
                self.effort = float(np.clip(call.args[0] / 100.0, -1.0, 1.0))
        if self.frame is not None:
            err = rotvec(self.frame @ cur.T)
        else:
            step = max(-YAW_STEP, min(YAW_STEP, self.yaw - now))
            err = rotvec((rot_z(now + step) @ DOWN) @ cur.T)
        if level is not None:
            t = unit(level[1])
            err = min_rotation(*level) + (t * float(np.dot(err, t)) if t is not None else 0.0)
        rot = np.clip(ROT_GAIN * err, -ROT_MAX, ROT_MAX)
        parts = [delta, rot] + ([np.array([self.effort])] if self.has_gripper else [])
        return np.concatenate(parts).astype(np.float64)
