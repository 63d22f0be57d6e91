"""A plain-Python probe of the whole ToolHang maneuver through the adapter's primitives.

Not the KB and not a baseline: an exploration script that drives robosuite's ToolHang
with the same primitives the KB has (``move_to``, ``orient_to``, ``level``, ``grip``,
executed by :class:`kintsugi.domains.robosuite.env.RoboSuiteEnv`), reading only the
observation dict, to find out which sequence of poses hangs the tool. Stage 1 is what
``kb/robosuite/tool_hang.kb`` does (the frame stood in the stand's mount); stage 2 (the
tool), ported to the KB's ``hang_tool`` schema in 040dcd6 after this probe's speed pass:

* grasp the tool at its centre from above, lift it;
* carry it flat with its handle across the hook, the hole over the hook's tab;
* lower the hole over the tab until it rests on the hook arm;
* swing the tool 90 degrees about its handle (the side beyond the arm's end going down)
  while the hole's centre follows ``SWING`` in the hook's plane;
* slide the hole along the arm toward the frame's corner, open, back out.

Where it stands (training seeds): with ``SETTINGS`` (the speed pass: higher gains,
shorter waits, the hand turning to point down while it backs off the frame, looser swing
tolerances) the environment's success signal turns true on seeds 0, 1, 2, 3, 4, 5 at
steps 448, 469, 454, 432, 503, 429 (``--slow``, the earlier settings: 585, 608, 581,
677, none in 750, 571); past the 500-step horizon the episode runs on (``--steps``;
robosuite's ``ignore_done`` is set). Per stage (seed 0): the frame stood in the mount
and let go by step 190, the tool grasped by 245, over the tab by 319, the swing 94
steps (90-155 over the seeds), slide, release and clear about 30. The ``SWING`` path was
found by a search over the hole's centre in the hook's plane that keeps the hole's ring
clear of the hook arm and its tab (0.6 mm margin) from the start over the tab to a
threaded pose. Tried, not kept: gain 8 for the frame's insertion broke every seed
(jams); gain 7 was no faster; 7.5-degree swing steps or 5 mm / 0.12 rad swing
tolerances were slower or stalled seed 1. Usage::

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


#: speed settings (gains, waits, thresholds); ``--set key=value`` overrides one. hg/dg: gains
#: over / down to the frame's grip; cw: steps closing on it; lz: hand height at which the
#: turn starts; tg/ag/ig: gains of the turn, the aim over the mount and the insertion; lw:
#: steps opening; bk: mm from the back-off point at which the move over the tool starts;
#: bo: once the hand is bo mm back from the mount, it turns to point down (0: off); og:
#: gain over the tool; ow: steps closing on it; ltz: hand height ending the tool's lift;
#: cg/tabg: gains of the carry and the lowering over the tab; sg: swing gain; st: swing
#: step, degrees; stol/rtol: the hole within stol mm of the path and the hand within rtol
#: rad before the next step; slg/sld: slide gain and how far along the arm (mm, negative:
#: toward the corner); rw: steps opening on the tool; swmax: advance the swing after at
#: most swmax steps whatever the hole's place (0: off; 6 and 9 were tried and fail)
SETTINGS = dict(hg=15, dg=15, cw=6, lz=950, tg=15, ag=15, ig=5, lw=8, bk=40, bo=60, og=15, ow=6, ltz=1050, cg=15, tabg=8, sg=15, st=5.0, stol=3.5, rtol=0.09, slg=10, sld=-20, rw=6, swmax=0)
#: the settings before the speed pass (570-680 steps on training seeds 0-3, 5)
SLOW = dict(hg=10, dg=15, cw=10, lz=980, tg=10, ag=10, ig=5, lw=15, bk=15, bo=0, og=10, ow=10, ltz=1080, cg=10, tabg=5, sg=10, st=5.0, stol=2.5, rtol=0.06, slg=6, sld=-25, rw=12, swmax=0)


def swing_point(phi: float) -> tuple[float, float]:
    for (p0, s0, h0), (p1, s1, h1) in zip(SWING, SWING[1:]):
        if phi <= p1:
            f = (phi - p0) / (p1 - p0)
            return s0 + f * (s1 - s0), h0 + f * (h1 - h0)
    return SWING[-1][1], SWING[-1][2]


def run(seed: int, steps: int, verbose: bool = False, settings: dict | None = None) -> int | None:
    K = dict(SETTINGS, **(settings or {}))
    marks = {}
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
            calls = [move(grip + (0, 0, 60), K['hg']), orient((0, 0, -1), down_x), C("grip", (-100,))]
            if np.linalg.norm(hand - grip - (0, 0, 60)) < 8 and rot_err((0, 0, -1), down_x) < 0.05:
                stage = "descend"
        elif stage == "descend":
            calls = [move(grip - (0, 0, 2), K['dg']), orient((0, 0, -1), down_x), C("grip", (-100,))]
            if np.linalg.norm(hand - grip + (0, 0, 2)) < 4:
                stage, wait = "close", 0
        elif stage == "close":
            calls = [move(grip, 15), C("grip", (100,))]
            wait += 1
            stage = "lift" if wait > K['cw'] else stage
        elif stage == "lift":
            calls = [move((grip[0], grip[1], 1000), 10), C("grip", (100,))]
            stage = "turn" if hand[2] > K['lz'] else stage
        elif stage == "turn":
            target = pt("base", (0, -100, 344))
            calls = [move(target, K['tg']), orient(*upright), C("grip", (100,))]
            if fz[2] > 0.998 and np.linalg.norm(hand - target) < 10:
                stage = "aim"
        elif stage in ("aim", "insert"):
            goal = mount0 + (0, 0, 25) if stage == "aim" else pt("base", MOUNT_FLOOR) + (0, 0, 1)
            level = C("level", ints(fz * 1000) + (0, 0, 1000))
            calls = [move(goal + hand - tip, K['ag'] if stage == "aim" else K['ig']), level, C("grip", (100,))]
            if stage == "aim" and np.linalg.norm((tip - goal)[:2]) < 1.5 and abs(tip[2] - goal[2]) < 8:
                stage = "insert"
            elif stage == "insert" and tip[2] < pt("base", MOUNT_FLOOR)[2] + 19:
                stage, wait = "let_go", 0
        elif stage == "let_go":
            calls = [C("hold", ()), C("grip", (-100,))]
            wait += 1
            stage = "back" if wait > K['lw'] else stage
        elif stage == "back":
            target = (mount0[0], mount0[1] - 120, hand[2])
            calls = [move(target, 10), C("grip", (-100,))]
            if K['bo'] and mount0[1] - hand[1] > K['bo']:
                calls.insert(1, orient((0, 0, -1), tx))
            stage = "over_tool" if np.linalg.norm(hand - target) < K['bk'] else stage
        elif stage in ("over_tool", "down_tool"):
            above = 80 if stage == "over_tool" else 0
            calls = [move(P("tool") + (0, 0, above), K['og'] if above else 15), orient((0, 0, -1), tx), C("grip", (-100,))]
            if stage == "over_tool" and np.linalg.norm(hand - P("tool") - (0, 0, 80)) < 8 and rot_err((0, 0, -1), tx) < 0.05:
                stage = "down_tool"
            elif stage == "down_tool" and np.linalg.norm(hand - P("tool")) < 4:
                stage, wait = "close_tool", 0
        elif stage == "close_tool":
            calls = [move(P("tool"), 15), C("grip", (100,))]
            wait += 1
            stage = "lift_tool" if wait > K['ow'] else stage
        elif stage == "lift_tool":
            calls = [move((P("tool")[0], P("tool")[1], 1100), 10), C("grip", (100,))]
            stage = "carry" if hand[2] > K['ltz'] else stage
        elif stage in ("carry", "onto_tab"):
            goal = end - 3.8 * u + (0, 0, 40 if stage == "carry" else 8)
            calls = [move(goal + hand - hole, K['cg'] if stage == "carry" else K['tabg']), orient((0, 0, -1), w), C("grip", (100,))]
            if stage == "carry" and np.linalg.norm(hole - goal) < 3 and float(tx @ w) > 0.998:
                stage = "onto_tab"
            elif stage == "onto_tab" and np.linalg.norm(hole - goal) < 2.5:
                stage, phi, wait = "swing", 0.0, 0
        elif stage == "swing":
            s, h = swing_point(phi)
            n = math.sin(math.radians(phi)) * u + math.cos(math.radians(phi)) * np.array((0.0, 0.0, 1.0))
            goal = end + s * u + (0, 0, h)
            calls = [move(goal + hand - hole, K['sg']), orient(-n, w), C("grip", (100,))]
            wait += 1
            if (np.linalg.norm(hole - goal) < K['stol'] and rot_err(-n, w) < K['rtol']) or (K['swmax'] and wait >= K['swmax']):
                if phi >= 90:
                    stage = "slide"
                phi, wait = min(90.0, phi + K['st']), 0
        elif stage == "slide":
            goal = end - 35 * u + (0, 0, 0.5)
            calls = [move(goal + hand - hole, K['slg']), orient(-u, w), C("grip", (100,))]
            if float((hole - end) @ u) < K['sld']:
                stage, wait = "release", 0
        elif stage == "release":
            calls = [C("hold", ()), C("grip", (-100,))]
            wait += 1
            stage = "clear" if wait > K['rw'] else stage
        else:  # clear: back out along the approach
            calls = [move(hand + 60 * u, 10), C("grip", (-100,))]
        result = env.execute(tuple(calls))
        if verbose and stage in ("swing", "slide") and t % 10 == 0:
            rel = hole - end
            print(f"step {t:4d}: {stage} angle {phi:.0f} hole s {float(rel @ u):.1f} h {rel[2]:.1f} across {float(rel @ w):.1f}")
        if stage != last:
            marks[stage] = t
            if verbose:
                print(f"step {t:4d}: {last} -> {stage}")
        if result.success and success_at is None:
            success_at = t + 1
            break
    print(f"seed {seed}: stage starts " + " ".join(f"{k}:{v}" for k, v in marks.items()), flush=True)
    return success_at


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=700)
    ap.add_argument("--verbose", action="store_true", help="print the hole's place in the hook's plane during the swing")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one of SETTINGS")
    ap.add_argument("--slow", action="store_true", help="start from the settings before the speed pass")
    args = ap.parse_args()
    settings = dict(SLOW) if args.slow else {}
    for kv in args.set:
        k, _, v = kv.partition("=")
        if k not in SETTINGS:
            ap.error(f"unknown setting {k!r} (known: {', '.join(SETTINGS)})")
        settings[k] = float(v)
    at = run(args.seed, args.steps, args.verbose, settings)
    print(f"seed {args.seed}: " + (f"success at step {at}" if at else f"no success in {args.steps} steps"))


if __name__ == "__main__":
    main()
