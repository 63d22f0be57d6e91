"""A plain-Python probe of the whole ToolHang maneuver through the adapter's primitives.

Not the KB and not a baseline: an exploration script that drives robosuite's ToolHang
with the same primitives the KB has (``move_to``, ``orient_to``, ``level``, ``grip``,
executed by :class:`kintsugi.domains.robosuite.env.RoboSuiteEnv`), reading only the
observation dict, to find out which sequence of poses hangs the tool. Stage 1 is what
``kb/robosuite/tool_hang.kb`` does (the frame stood in the stand's mount); stage 2 (the
tool) is the part the KB does not have yet:

* grasp the tool at its centre from above, lift it;
* carry it flat with its handle across the hook, the hole over the hook's tab;
* lower the hole over the tab until it rests on the hook arm;
* swing the tool 90 degrees about its handle (the side beyond the arm's end going down)
  while the hole's centre follows ``SWING`` in the hook's plane;
* slide the hole along the arm toward the frame's corner, open, back out.

Where it stands (training seeds): the environment's success signal turns true on seeds
0, 1, 2, 3 and 5 at steps 585, 608, 581, 677 and 571, past the 500-step horizon
(``--steps`` lets the episode run on; robosuite's ``ignore_done`` is set); seed 4 does
not finish in 750 steps. The ``SWING`` path was found by a search over the hole's centre
in the hook's plane that keeps the hole's ring clear of the hook arm and its tab (0.6 mm
margin) from the start over the tab to a threaded pose; an earlier hand-made path
stalled 35 degrees in. Time: the frame stage takes about 210 steps, the swing 150-210
(it advances 5 degrees only once the hole is within 2.5 mm of the path and the hand
within 0.06 rad). Tried for speed, not kept: gain 8 for the frame's insertion broke every
seed (jams); shorter waits with gain 15 / 10 for the carry and the lowering over the tab
gave 552 and 613 steps on seeds 0 and 1; 10-degree swing steps where the path stands
still broke seeds 1 and 2. Fitting both stages in 500 steps is still open. Usage::

    MUJOCO_GL=egl python benchmarks/robosuite/tool_hang_probe.py --seed 0 --steps 700

Prints one line per stage change and the first step at which ``_check_success()`` holds.
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

#: hook-plane path of the hole's centre during the swing: (angle deg, s mm along the hook
#: from its free end, h mm up from its axis)
SWING = ((0, -4.0, 8.0), (5, -4.5, 7.0), (15, -5.0, 6.0), (20, -5.5, 5.0), (25, -6.0, 4.0), (55, -6.0, 4.0), (60, -7.0, 3.5), (65, -9.0, 3.0), (70, -10.5, 2.5), (75, -12.0, 2.0), (90, -12.0, 2.0))
#: offsets in the parts' own axes, mm (as in tool_hang.kb's part_off rows)
FRAME_GRIP = (0, 0, -34)
FRAME_TIP = (0, 0, -221)
HOOK_END = (-91.2, 0, 0)  # the hook arm's free end face, on its axis
TOOL_HOLE = (-93.5, 0, 0)  # the centre of the hole the hook goes through
MOUNT_TOP = (0, 45, 155)
MOUNT_FLOOR = (0, 45, 5)


def swing_point(phi: float) -> tuple[float, float]:
    for (p0, s0, h0), (p1, s1, h1) in zip(SWING, SWING[1:]):
        if phi <= p1:
            f = (phi - p0) / (p1 - p0)
            return s0 + f * (s1 - s0), h0 + f * (h1 - h0)
    return SWING[-1][1], SWING[-1][2]


def run(seed: int, steps: int, verbose: bool = False) -> int | None:
    from kintsugi.domain import EpisodeSpec, PrimitiveCall as C
    from kintsugi.domains.robosuite.env import RoboSuiteEnv
    from kintsugi.domains.robosuite.skills import quat_matrix

    env = RoboSuiteEnv(EpisodeSpec("robosuite", "tool_hang", f"tool_hang/probe/{seed}", steps, "tool_hang", seed, {"task": "tool_hang"}))
    env.reset()  # the adapter's `done` at the horizon is ignored here: robosuite runs on (ignore_done)

    def R(k):
        return quat_matrix(env.obs[k + "_quat"])

    def P(k):
        return np.asarray(env.obs[k + "_pos"], dtype=float) * 1000.0

    def pt(k, off):
        return P(k) + R(k) @ np.asarray(off, dtype=float)

    def ints(v):
        return tuple(int(round(float(x))) for x in v)

    def move(target, gain):
        return C("move_to", ints(target) + (int(gain),))

    def orient(z, x):
        return C("orient_to", ints(np.asarray(z) * 1000) + ints(np.asarray(x) * 1000))

    def rot_err(z, x):
        zz = np.asarray(z, float) / np.linalg.norm(z)
        xx = np.asarray(x, float) - zz * float(np.dot(x, zz))
        xx /= np.linalg.norm(xx)
        want = np.stack([xx, np.cross(zz, xx), zz], axis=1)
        cur = R("robot0_eef")
        return math.acos(max(-1.0, min(1.0, (np.trace(want @ cur.T) - 1) / 2)))

    stage, wait, phi, success_at = "hover", 0, 0.0, None
    mount0 = pt("base", MOUNT_TOP)
    for t in range(steps):
        hand = P("robot0_eef")
        fz = R("frame")[:, 2]
        grip, tip = pt("frame", FRAME_GRIP), pt("frame", FRAME_TIP)
        down_x = -fz  # stage 1: the hand's x axis along the rod toward the tip
        upright = ((0, 1, 0), (0, 0, -1))  # approach +y, hand x down: rod upright, tip down
        u = -R("frame")[:, 0]
        u[2] = 0.0
        u /= np.linalg.norm(u)  # along the hook, from the corner to its free end
        end = pt("frame", HOOK_END)
        w = np.cross((0, 0, 1), u)
        w = -w if w[1] > 0 else w  # across the hook, toward the tool's side (-y)
        hole = pt("tool", TOOL_HOLE)
        tx = R("tool")[:, 0]
        last = stage
        if stage == "hover":
            calls = [move(grip + (0, 0, 60), 10), orient((0, 0, -1), down_x), C("grip", (-100,))]
            if np.linalg.norm(hand - grip - (0, 0, 60)) < 8 and rot_err((0, 0, -1), down_x) < 0.05:
                stage = "descend"
        elif stage == "descend":
            calls = [move(grip - (0, 0, 2), 15), orient((0, 0, -1), down_x), C("grip", (-100,))]
            if np.linalg.norm(hand - grip + (0, 0, 2)) < 4:
                stage, wait = "close", 0
        elif stage == "close":
            calls = [move(grip, 15), C("grip", (100,))]
            wait += 1
            stage = "lift" if wait > 10 else stage
        elif stage == "lift":
            calls = [move((grip[0], grip[1], 1000), 10), C("grip", (100,))]
            stage = "turn" if hand[2] > 980 else stage
        elif stage == "turn":
            target = pt("base", (0, -100, 344))
            calls = [move(target, 10), orient(*upright), C("grip", (100,))]
            if fz[2] > 0.998 and np.linalg.norm(hand - target) < 10:
                stage = "aim"
        elif stage in ("aim", "insert"):
            goal = mount0 + (0, 0, 25) if stage == "aim" else pt("base", MOUNT_FLOOR) + (0, 0, 1)
            level = C("level", ints(fz * 1000) + (0, 0, 1000))
            calls = [move(goal + hand - tip, 10 if stage == "aim" else 5), level, C("grip", (100,))]
            if stage == "aim" and np.linalg.norm((tip - goal)[:2]) < 1.5 and abs(tip[2] - goal[2]) < 8:
                stage = "insert"
            elif stage == "insert" and tip[2] < pt("base", MOUNT_FLOOR)[2] + 19:
                stage, wait = "let_go", 0
        elif stage == "let_go":
            calls = [C("hold", ()), C("grip", (-100,))]
            wait += 1
            stage = "back" if wait > 15 else stage
        elif stage == "back":
            target = (mount0[0], mount0[1] - 120, hand[2])
            calls = [move(target, 10), C("grip", (-100,))]
            stage = "over_tool" if np.linalg.norm(hand - target) < 15 else stage
        elif stage in ("over_tool", "down_tool"):
            above = 80 if stage == "over_tool" else 0
            calls = [move(P("tool") + (0, 0, above), 10 if above else 15), orient((0, 0, -1), tx), C("grip", (-100,))]
            if stage == "over_tool" and np.linalg.norm(hand - P("tool") - (0, 0, 80)) < 8 and rot_err((0, 0, -1), tx) < 0.05:
                stage = "down_tool"
            elif stage == "down_tool" and np.linalg.norm(hand - P("tool")) < 4:
                stage, wait = "close_tool", 0
        elif stage == "close_tool":
            calls = [move(P("tool"), 15), C("grip", (100,))]
            wait += 1
            stage = "lift_tool" if wait > 10 else stage
        elif stage == "lift_tool":
            calls = [move((P("tool")[0], P("tool")[1], 1100), 10), C("grip", (100,))]
            stage = "carry" if hand[2] > 1080 else stage
        elif stage in ("carry", "onto_tab"):
            goal = end - 3.8 * u + (0, 0, 40 if stage == "carry" else 8)
            calls = [move(goal + hand - hole, 10 if stage == "carry" else 5), orient((0, 0, -1), w), C("grip", (100,))]
            if stage == "carry" and np.linalg.norm(hole - goal) < 3 and float(tx @ w) > 0.998:
                stage = "onto_tab"
            elif stage == "onto_tab" and np.linalg.norm(hole - goal) < 2.5:
                stage, phi = "swing", 0.0
        elif stage == "swing":
            s, h = swing_point(phi)
            n = math.sin(math.radians(phi)) * u + math.cos(math.radians(phi)) * np.array((0.0, 0.0, 1.0))
            goal = end + s * u + (0, 0, h)
            calls = [move(goal + hand - hole, 10), orient(-n, w), C("grip", (100,))]
            if np.linalg.norm(hole - goal) < 2.5 and rot_err(-n, w) < 0.06:
                if phi >= 90:
                    stage = "slide"
                phi = min(90.0, phi + 5.0)
        elif stage == "slide":
            goal = end - 35 * u + (0, 0, 0.5)
            calls = [move(goal + hand - hole, 6), orient(-u, w), C("grip", (100,))]
            if float((hole - end) @ u) < -25:
                stage, wait = "release", 0
        elif stage == "release":
            calls = [C("hold", ()), C("grip", (-100,))]
            wait += 1
            stage = "clear" if wait > 12 else stage
        else:  # clear: back out along the approach
            calls = [move(hand + 60 * u, 10), C("grip", (-100,))]
        result = env.execute(tuple(calls))
        if verbose and stage in ("swing", "slide") and t % 10 == 0:
            rel = hole - end
            print(f"step {t:4d}: {stage} angle {phi:.0f} hole s {float(rel @ u):.1f} h {rel[2]:.1f} across {float(rel @ w):.1f}")
        if stage != last:
            print(f"step {t:4d}: {last} -> {stage}")
        if result.success and success_at is None:
            success_at = t + 1
            print(f"step {success_at:4d}: success (_check_success)")
            break
    return success_at


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=700)
    ap.add_argument("--verbose", action="store_true", help="print the hole's place in the hook's plane during the swing")
    args = ap.parse_args()
    at = run(args.seed, args.steps, args.verbose)
    print(f"seed {args.seed}: " + (f"success at step {at}" if at else f"no success in {args.steps} steps"))


if __name__ == "__main__":
    main()
