"""MetaWorld task names, benchmark membership and the seed splits of the adapter's banks.

The lists are the MetaWorld v3 benchmark definitions (``metaworld.env_dict.MT10_V3`` and
``MT50_V3``, in that order); they are written out here so that banks can be listed
without importing MuJoCo. ``tests/test_metaworld.py`` checks them against the package.

Seeds
-----
An episode of task ``t`` with seed ``s`` is the environment that MetaWorld's own
``ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[f"{t}-goal-observable"](seed=s)`` builds (object
and goal positions drawn with ``np.random.seed(s)``), reset once. Episode ``i`` of a
task (``0 <= i < episodes``) uses

* split ``train``:   seed ``TRAIN_BASE + i``   = ``0 .. 9999``
* split ``heldout``: seed ``HELDOUT_BASE + i`` = ``10000 .. 19999``

so the splits are disjoint for any ``episodes <= SPLIT_SIZE`` (10,000 per task).
"""

from __future__ import annotations

MT10 = (
    "reach-v3",
    "push-v3",
    "pick-place-v3",
    "door-open-v3",
    "drawer-open-v3",
    "drawer-close-v3",
    "button-press-topdown-v3",
    "peg-insert-side-v3",
    "window-open-v3",
    "window-close-v3",
)

MT50 = (
    "assembly-v3",
    "basketball-v3",
    "bin-picking-v3",
    "box-close-v3",
    "button-press-topdown-v3",
    "button-press-topdown-wall-v3",
    "button-press-v3",
    "button-press-wall-v3",
    "coffee-button-v3",
    "coffee-pull-v3",
    "coffee-push-v3",
    "dial-turn-v3",
    "disassemble-v3",
    "door-close-v3",
    "door-lock-v3",
    "door-open-v3",
    "door-unlock-v3",
    "hand-insert-v3",
    "drawer-close-v3",
    "drawer-open-v3",
    "faucet-open-v3",
    "faucet-close-v3",
    "hammer-v3",
    "handle-press-side-v3",
    "handle-press-v3",
    "handle-pull-side-v3",
    "handle-pull-v3",
    "lever-pull-v3",
    "pick-place-wall-v3",
    "pick-out-of-hole-v3",
    "pick-place-v3",
    "plate-slide-v3",
    "plate-slide-side-v3",
    "plate-slide-back-v3",
    "plate-slide-back-side-v3",
    "peg-insert-side-v3",
    "peg-unplug-side-v3",
    "soccer-v3",
    "stick-push-v3",
    "stick-pull-v3",
    "push-v3",
    "push-wall-v3",
    "push-back-v3",
    "reach-v3",
    "reach-wall-v3",
    "shelf-place-v3",
    "sweep-into-v3",
    "sweep-v3",
    "window-open-v3",
    "window-close-v3",
)

BENCHMARKS = {"mt10": MT10, "mt50": MT50}

HORIZON = 500
DEFAULT_EPISODES = 50
SPLIT_SIZE = 10_000
SPLITS = {"train": 0, "heldout": 10_000}
TRAIN_BASE = SPLITS["train"]
HELDOUT_BASE = SPLITS["heldout"]


def task_const(task: str) -> str:
    """The task as a clingo constant: ``reach-v3`` -> ``reach_v3``."""
    return task.replace("-", "_")


def canonical_task(name: str) -> str | None:
    """``reach-v3``, ``reach_v3`` or ``reach`` -> ``reach-v3``; None for an unknown task."""
    n = name.strip().lower().replace("_", "-")
    if not n.endswith("-v3"):
        n += "-v3"
    return n if n in MT50 else None


def seed_of(split: str, index: int) -> int:
    return SPLITS[split] + index
