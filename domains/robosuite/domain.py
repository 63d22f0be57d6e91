"""The RoboSuite domain: banks of (task, seed) episodes, environments, the scripted baseline.

Banks
-----
``single_arm``
    The 15 single-arm tasks (Lift, Stack, Door, Wipe, ToolHang, the four NutAssembly and
    the six PickPlace variants), ``episodes`` per task (default 5).
``core``
    Lift, Stack, Door, NutAssemblySquare and PickPlaceCan (a small bank for ablations).
``<task>``
    One task: ``Lift``, ``lift``, ``PickPlaceCan``, ``pick_place_can``, ...
``<task>@<seed>``
    One episode of a task with that seed (split and episodes are ignored).

Options: ``split`` = ``train`` (seeds 0..9999, the default) or ``heldout`` (seeds
10000..19999); ``episodes`` per task. Episode ``i`` of a task uses seed
``base(split) + i`` (:mod:`.tasks`). Horizon 500; success is ``env._check_success()``
after any step. Episode ids are ``<task>/<split>/<seed>``; the family is the task.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any, Mapping

from kintsugi.domain import Domain, EpisodeSpec
from kintsugi.errors import DomainError

from .tasks import BENCHMARKS, DEFAULT_EPISODES, HORIZON, MAX_SEED, SPLIT_SIZE, SPLITS, TASKS, canonical_task, seed_of


def repo_kb(*parts: str) -> str | None:
    for base in (Path(__file__).resolve().parents[2], Path.cwd()):
        p = base.joinpath("kb", *parts)
        if p.exists():
            return str(p)
    return None


def require_robosuite() -> None:
    """Fail early (exit 5) when robosuite is not installed, before any episode runs."""
    if importlib.util.find_spec("robosuite") is None:
        raise DomainError("robosuite is not installed; pip install -e '.[robosuite]' (robosuite==1.5.2, mujoco==3.3.0)")


class RoboSuiteDomain(Domain):
    name = "robosuite"

    def banks(self) -> Mapping[str, str]:
        return {
            "single_arm": f"the 15 single-arm tasks x episodes per task (default {DEFAULT_EPISODES})",
            "core": "Lift, Stack, Door, NutAssemblySquare, PickPlaceCan x episodes per task (for ablations)",
            "<task>": "one task, e.g. Lift or pick_place_can (" + ", ".join(TASKS) + ")",
            "<task>@<seed>": "one episode of a task with that seed, e.g. Lift@7",
        }

    def tasks(self, bank: str) -> tuple[str, ...]:
        if bank in BENCHMARKS:
            return BENCHMARKS[bank]
        task = canonical_task(bank.split("@", 1)[0])
        if task is None:
            raise DomainError(f"unknown robosuite bank {bank!r} (banks: single_arm, a task such as Lift, or <task>@<seed>; tasks: {', '.join(TASKS)})")
        return (task,)

    def episodes(self, bank: str, **options: Any) -> list[EpisodeSpec]:
        tasks = self.tasks(bank)
        if "@" in bank:
            text = bank.split("@", 1)[1]
            if not text.isdigit() or int(text) > MAX_SEED:
                raise DomainError(f"bad seed {text!r} in bank {bank!r}: a seed is an integer in 0..{MAX_SEED}")
            seed = int(text)
            require_robosuite()
            return [EpisodeSpec("robosuite", bank, f"{tasks[0]}/seed/{seed}", HORIZON, tasks[0], seed, {"task": tasks[0], "split": "seed"})]
        split = options.get("split") or "train"
        if split not in SPLITS:
            raise DomainError(f"unknown split {split!r} (splits: {', '.join(SPLITS)})")
        n = options.get("episodes")
        n = DEFAULT_EPISODES if n is None else int(n)
        if not 1 <= n <= SPLIT_SIZE:
            raise DomainError(f"episodes per task must be in 1..{SPLIT_SIZE}, got {n}")
        require_robosuite()
        return [
            EpisodeSpec("robosuite", bank, f"{task}/{split}/{seed_of(split, i)}", HORIZON, task, seed_of(split, i), {"task": task, "split": split})
            for task in tasks
            for i in range(n)
        ]

    def make_env(self, spec: EpisodeSpec):
        from .env import RoboSuiteEnv

        return RoboSuiteEnv(spec)

    def default_kb(self) -> str | None:
        return repo_kb("robosuite", "robosuite.kb")

    def baselines(self) -> Mapping[str, Any]:
        from .baseline import scripted

        return {"scripted": scripted}


DOMAIN = RoboSuiteDomain
