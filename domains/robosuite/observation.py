"""S0 for RoboSuite: the observation dict as object-centric, named integer facts.

Only the keys robosuite puts in the observation dict are read (no simulator state).
Entities are the objects the dict names (``cube_pos`` -> ``cube``, ``cubeA_pos`` ->
``cube_a``, ``SquareNut_pos`` -> ``square_nut``, ``wipe_centroid`` -> ``wipe_centroid``)
and the hand (``robot0_eef_*``). Raw facts (declared in ``contract.kb``):

* ``task_name(T)``;
* ``pos(E, A, V)``: position of entity ``E`` along axis ``A``, mm (world frame: x away
  from the robot's base, y to its left, z up; the table top is at z ~ 800-820);
* ``yaw(E, D)``: direction of ``E``'s x axis in the table plane, degrees in [-180, 180);
* ``tilt(E, D)``: angle between ``E``'s z axis and the vertical, degrees (0 = upright;
  for the hand, 0 = pointing straight down);
* ``heading(E, CX, CY)``: the unit x axis of ``E`` in the table plane x1000 (so the KB can
  place points along an object without trigonometry);
* ``axis(E, A, CX, CY, CZ)``: the direction of ``E``'s own axis ``A`` (x, y, z) in the world
  frame, x1000 (the columns of its rotation matrix; a point fixed on an object at offset
  (a, b, c) in its own axes is at ``pos + (a*X + b*Y + c*Z) / 1000``);
* ``rel(E, A, V)``: robosuite's own relative vector object minus hand (``gripper_to_*``,
  ``*_to_eef_pos``), mm, where the dict has one;
* ``opening(V)``: the finger gap, mm (about 80 open, 0 closed empty);
* ``hinge(D)``, ``latch(D)``: Door's hinge and handle angles, degrees;
* ``wiped(P)``, ``contact(C)``, ``radius(E, R)``: Wipe's wiped percentage, the tool's
  contact flag (0/1) and the stain's radius, mm;
* ``flag(F, V)``: ToolHang's ``frame_is_assembled`` / ``tool_on_frame`` (0/1).

Positions are rounded to ``pos_mm`` (default 1 mm), angles to ``deg`` (default 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from .skills import quat_matrix, yaw_deg
from .tasks import snake

AXES = ("x", "y", "z")
HAND = "hand"
#: relative-vector keys (object minus hand) -> entity
REL_KEYS = {
    "gripper_to_cube_pos": "cube",
    "gripper_to_cubeA": "cube_a",
    "gripper_to_cubeB": "cube_b",
    "handle_to_eef_pos": "handle",
    "door_to_eef_pos": "door",
    "gripper_to_wipe_centroid": "wipe_centroid",
}
SKIP = {"object-state", "robot0_proprio-state"}


@dataclass(frozen=True)
class Quantization:
    pos_mm: int = 1
    deg: int = 1
    heading_milli: int = 10
    axis_milli: int = 1

    def __post_init__(self) -> None:
        if min(self.pos_mm, self.deg, self.heading_milli, self.axis_milli) < 1:
            raise ValueError("quantization steps must be positive integers")


DEFAULT_Q = Quantization()


def quantize(value: float, step: int) -> int:
    """Round to the nearest multiple of ``step`` (halves toward +inf), no negative zero."""
    return int(math.floor(value / step + 0.5)) * step + 0


def wrap_deg(d: float) -> float:
    return (d + 180.0) % 360.0 - 180.0


def entities(obs: Mapping[str, Any]) -> dict[str, tuple[str, str | None]]:
    """Entity name -> (position key, quaternion key or None), in a fixed order."""
    out: dict[str, tuple[str, str | None]] = {}
    for key in sorted(obs):
        if key.startswith("robot0_") or "_to_" in key or key in SKIP:
            continue
        if key.endswith("_pos"):
            base = key[:-4]
        elif key == "wipe_centroid":
            base = key
        else:
            continue
        qkey = base + "_quat"
        out[snake(base)] = (key, qkey if qkey in obs else None)
    return out


def raw_facts(obs: Mapping[str, Any], task: str, q: Quantization = DEFAULT_Q) -> tuple[tuple, ...]:
    """S0 facts of one observation dict, in a fixed order."""
    if "robot0_eef_pos" not in obs or "robot0_eef_quat" not in obs:
        raise ValueError("a robosuite observation needs robot0_eef_pos and robot0_eef_quat")
    facts: list[tuple] = [("task_name", task)]

    def pose(name: str, p, quat) -> None:
        for k, axis in enumerate(AXES):
            facts.append(("pos", name, axis, quantize(float(p[k]) * 1000.0, q.pos_mm)))
        if quat is None:
            return
        m = quat_matrix(quat)
        yaw = wrap_deg(yaw_deg(m))
        facts.append(("yaw", name, (quantize(yaw, q.deg) + 180) % 360 - 180))
        zz = max(-1.0, min(1.0, float(m[2, 2])))
        tilt = math.degrees(math.acos(abs(zz)))
        facts.append(("tilt", name, quantize(tilt, q.deg)))
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        facts.append(("heading", name, quantize(c * 1000.0, q.heading_milli), quantize(s * 1000.0, q.heading_milli)))
        for k, axis in enumerate(AXES):
            facts.append(("axis", name, axis) + tuple(quantize(float(m[i, k]) * 1000.0, q.axis_milli) for i in range(3)))

    pose(HAND, obs["robot0_eef_pos"], obs["robot0_eef_quat"])
    for name, (pkey, qkey) in entities(obs).items():
        pose(name, obs[pkey], obs[qkey] if qkey else None)
    for key, name in REL_KEYS.items():
        if key in obs:
            for k, axis in enumerate(AXES):
                facts.append(("rel", name, axis, quantize(float(obs[key][k]) * 1000.0, q.pos_mm)))
    if "robot0_gripper_qpos" in obs and len(obs["robot0_gripper_qpos"]) >= 2:
        g = obs["robot0_gripper_qpos"]
        facts.append(("opening", quantize((float(g[0]) - float(g[1])) * 1000.0, q.pos_mm)))
    if "hinge_qpos" in obs:
        facts.append(("hinge", quantize(math.degrees(float(_scalar(obs["hinge_qpos"]))), q.deg)))
    if "handle_qpos" in obs:
        facts.append(("latch", quantize(math.degrees(float(_scalar(obs["handle_qpos"]))), q.deg)))
    if "proportion_wiped" in obs:
        facts.append(("wiped", quantize(100.0 * float(_scalar(obs["proportion_wiped"])), 1)))
    if "robot0_contact" in obs:
        facts.append(("contact", int(bool(_scalar(obs["robot0_contact"])))))
    if "wipe_radius" in obs:
        facts.append(("radius", "wipe_centroid", quantize(1000.0 * float(_scalar(obs["wipe_radius"])), q.pos_mm)))
    for flag in ("frame_is_assembled", "tool_on_frame"):
        if flag in obs:
            facts.append(("flag", flag, int(bool(_scalar(obs[flag])))))
    return tuple(facts)


def _scalar(v: Any) -> float:
    try:
        return float(v[0])
    except (TypeError, IndexError):
        return float(v)


def describe(obs: Mapping[str, Any]) -> str:
    """A one-line human summary (mm), for logs."""
    mm = lambda v: "(" + ", ".join(f"{1000 * float(x):.0f}" for x in v) + ")"  # noqa: E731
    parts = [f"hand {mm(obs['robot0_eef_pos'])}"]
    for name, (pkey, _q) in entities(obs).items():
        parts.append(f"{name} {mm(obs[pkey])}")
    return " ".join(parts)
