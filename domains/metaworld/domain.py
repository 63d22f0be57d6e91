"""The MetaWorld domain: banks of (task, seed) episodes, environments, the scripted baseline.

Banks
-----
``mt10``, ``mt50``
    The tasks of the MT10 / MT50 benchmarks (MetaWorld v3), ``episodes`` per task.
``<task>``
    One task, e.g. ``reach-v3`` (also ``reach_v3`` or ``reach``).

Options: ``split`` = ``train`` (seeds 0..9999, the default) or ``heldout`` (seeds
10000..19999); ``episodes`` per task (default 50). Episode ``i`` of a task uses seed
``base(split) + i`` (see :mod:`.tasks`). Horizon 500 steps, MetaWorld's
``max_path_length``; success is ``info["success"]`` at any step.

Episode ids are ``<task>/<split>/<seed>``; the family is the task, so summaries show a
per-task table.
"""

from __future__ import annotations

from typing import Any, Mapping

from kintsugi.domain import BankOptions, Domain, EpisodeSpec, Split, repo_kb
from kintsugi.errors import DomainError

from .env import MetaWorldEnv
from .tasks import BENCHMARKS, DEFAULT_EPISODES, HORIZON, MT50, SPLIT_SIZE, SPLITS, canonical_task, seed_of



class MetaWorldDomain(Domain):
    name = "metaworld"

    def banks(self) -> Mapping[str, str]:
        out = {
            "mt10": f"the 10 MT10 tasks x episodes per task (default {DEFAULT_EPISODES})",
            "mt50": f"the 50 MT50 tasks x episodes per task (default {DEFAULT_EPISODES})",
            "<task>": "one task, e.g. reach-v3 (" + ", ".join(MT50[:3]) + ", ...)",
        }
        return out

    def tasks(self, bank: str) -> tuple[str, ...]:
        if bank in BENCHMARKS:
            return BENCHMARKS[bank]
        task = canonical_task(bank)
        if task is None:
            raise DomainError(f"unknown metaworld bank {bank!r} (banks: mt10, mt50, or a task name such as reach-v3)")
        return (task,)

    def episodes(self, bank: str, **options: Any) -> list[EpisodeSpec]:
        split = options.get("split") or "train"
        if split not in SPLITS:
            raise DomainError(f"unknown split {split!r} (splits: {', '.join(SPLITS)})")
        n = options.get("episodes")
        n = DEFAULT_EPISODES if n is None else int(n)
        if not 1 <= n <= SPLIT_SIZE:
            raise DomainError(f"episodes per task must be in 1..{SPLIT_SIZE}, got {n}")
        return [
            EpisodeSpec("metaworld", bank, f"{task}/{split}/{seed_of(split, i)}", HORIZON, task, seed_of(split, i), {"task": task, "split": split})
            for task in self.tasks(bank)
            for i in range(n)
        ]

    def splits(self) -> Mapping[str, Split]:
        return {
            "train": Split("train", "train", f"seeds 0..{SPLIT_SIZE - 1} of every task (--split train, the default)"),
            "heldout": Split("heldout", "heldout", f"seeds {SPLIT_SIZE}..{2 * SPLIT_SIZE - 1} of every task (--split heldout)"),
        }

    def split_of(self, bank: str, options: BankOptions = BankOptions()) -> str:
        split = options.split or "train"
        if split not in SPLITS:
            raise DomainError(f"unknown split {split!r} (splits: {', '.join(SPLITS)})")
        return split

    def make_env(self, spec: EpisodeSpec) -> MetaWorldEnv:
        return MetaWorldEnv(spec)

    def default_kb(self) -> str | None:
        return repo_kb("metaworld", "metaworld.kb")

    def baselines(self) -> Mapping[str, Any]:
        from .baseline import scripted

        return {"scripted": scripted}


DOMAIN = MetaWorldDomain
