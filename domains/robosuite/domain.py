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
The splits are :class:`kintsugi.domain.SeedSplits` (shared with MetaWorld); a
``<task>@<seed>`` bank belongs to the split of its seed (held out from 10000 up), so the
held-out guard refuses it as a focus or protect bank without ``--allow-heldout``.
"""

from __future__ import annotations

import importlib.util
from typing import Any, Mapping

from kintsugi.domain import BankOptions, EpisodeSpec, SeedSplitDomain, SeedSplits, Split, repo_kb
from kintsugi.errors import DomainError

from .tasks import BENCHMARKS, DEFAULT_EPISODES, HORIZON, MAX_SEED, SPLIT_SIZE, TASKS, canonical_task


def require_robosuite() -> None:
    """Fail early (exit 5) when robosuite is not installed, before any episode runs."""
    if importlib.util.find_spec("robosuite") is None:
        raise DomainError("robosuite is not installed; pip install -e '.[robosuite]' (robosuite==1.5.2, mujoco==3.3.0)")


class RoboSuiteDomain(SeedSplitDomain):
    name = "robosuite"
    #: the train/held-out seed ranges shared with MetaWorld (:class:`kintsugi.domain.SeedSplits`)
    seed_splits = SeedSplits(SPLIT_SIZE)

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

    @staticmethod
    def _single_seed(bank: str) -> int | None:
        """The seed of a ``<task>@<seed>`` bank, None for other banks. Raises :class:`DomainError`."""
        if "@" not in bank:
            return None
        text = bank.split("@", 1)[1]
        if not text.isdigit() or int(text) > MAX_SEED:
            raise DomainError(f"bad seed {text!r} in bank {bank!r}: a seed is an integer in 0..{MAX_SEED}")
        return int(text)

    def episodes(self, bank: str, **options: Any) -> list[EpisodeSpec]:
        tasks = self.tasks(bank)
        seed = self._single_seed(bank)
        if seed is not None:
            require_robosuite()
            return [EpisodeSpec("robosuite", bank, f"{tasks[0]}/seed/{seed}", HORIZON, tasks[0], seed, {"task": tasks[0], "split": "seed"})]
        split, seeds = self.seed_splits.seeds(options.get("split"), options.get("episodes"), DEFAULT_EPISODES)
        require_robosuite()
        return [
            EpisodeSpec("robosuite", bank, f"{task}/{split}/{seed}", HORIZON, task, seed, {"task": task, "split": split})
            for task in tasks
            for seed in seeds
        ]

    def splits(self) -> Mapping[str, Split]:
        n = self.seed_splits.size
        return self.seed_splits.splits({
            "train": f"also <task>@<seed> with a seed below {n}",
            "heldout": f"also <task>@<seed> with a seed from {n} up",
        })

    def split_of(self, bank: str, options: BankOptions = BankOptions()) -> str:
        """``--split`` for the task banks; a ``<task>@<seed>`` bank belongs to its seed's split."""
        split = self.seed_splits.check(options.split)
        self.tasks(bank)
        seed = self._single_seed(bank)
        return split if seed is None else self.seed_splits.split_of_seed(seed)

    def make_env(self, spec: EpisodeSpec):
        from .env import RoboSuiteEnv

        return RoboSuiteEnv(spec)

    def default_kb(self) -> str | None:
        return repo_kb("robosuite", "robosuite.kb")

    def baselines(self) -> Mapping[str, Any]:
        from .baseline import scripted

        return {"scripted": scripted}


DOMAIN = RoboSuiteDomain
