"""RoboSuite task names, the fixed environment settings and the seed splits of the banks.

Written out here so that banks can be listed without importing robosuite or MuJoCo.

Seeds
-----
Episode ``i`` of a task (``0 <= i < episodes``) uses seed

* split ``train``:   ``TRAIN_BASE + i``   = ``0 .. 9999``
* split ``heldout``: ``HELDOUT_BASE + i`` = ``10000 .. 19999``

so the splits are disjoint for any ``episodes <= SPLIT_SIZE``. A single seeded episode
is the bank ``<task>@<seed>`` (any seed in ``0 .. 2**31 - 1``).
"""

from __future__ import annotations

import re

#: KB task constant -> robosuite environment class name, in the bank's order
TASKS = {
    "lift": "Lift",
    "stack": "Stack",
    "door": "Door",
    "wipe": "Wipe",
    "tool_hang": "ToolHang",
    "nut_assembly": "NutAssembly",
    "nut_assembly_round": "NutAssemblyRound",
    "nut_assembly_square": "NutAssemblySquare",
    "nut_assembly_single": "NutAssemblySingle",
    "pick_place": "PickPlace",
    "pick_place_single": "PickPlaceSingle",
    "pick_place_bread": "PickPlaceBread",
    "pick_place_can": "PickPlaceCan",
    "pick_place_cereal": "PickPlaceCereal",
    "pick_place_milk": "PickPlaceMilk",
}
SINGLE_ARM = tuple(TASKS)
#: a small bank for ablations and quick checks: one task per schema the KB has solved
CORE = ("lift", "stack", "door", "nut_assembly_square", "pick_place_can")
BENCHMARKS = {"single_arm": SINGLE_ARM, "core": CORE}

#: the project's fixed settings (the paper names none of them)
ROBOT = "Panda"
CONTROLLER = "BASIC"
HORIZON = 500
ENV_KWARGS = {
    "has_renderer": False,
    "has_offscreen_renderer": False,
    "use_camera_obs": False,
    "horizon": HORIZON,
    "hard_reset": False,
    "ignore_done": True,
}

DEFAULT_EPISODES = 5
SPLIT_SIZE = 10_000
SPLITS = {"train": 0, "heldout": 10_000}
TRAIN_BASE = SPLITS["train"]
HELDOUT_BASE = SPLITS["heldout"]
MAX_SEED = 2**31 - 1


def snake(name: str) -> str:
    """``PickPlaceCan`` -> ``pick_place_can``, ``cubeA`` -> ``cube_a``."""
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name).lower()


def canonical_task(name: str) -> str | None:
    """``PickPlaceCan``, ``pick_place_can``, ``pick-place-can`` -> ``pick_place_can``; None if unknown."""
    n = snake(name.strip()).replace("-", "_")
    return n if n in TASKS else None


def env_name(task: str) -> str:
    return TASKS[task]


def seed_of(split: str, index: int) -> int:
    return SPLITS[split] + index
