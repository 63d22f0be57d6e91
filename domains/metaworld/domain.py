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

from kintsugi.domain import EpisodeSpec, SeedSplitDomain, SeedSplits, repo_kb
from kintsugi.errors import DomainError

from .env import MetaWorldEnv
from .tasks import BENCHMARKS, DEFAULT_EPISODES, HORIZON, MT50, SPLIT_SIZE, canonical_task


class MetaWorldDomain(SeedSplitDomain):
    name = "metaworld"
    #: the train/held-out seed ranges shared with RoboSuite (:class:`kintsugi.domain.SeedSplits`)
    seed_splits = SeedSplits(SPLIT_SIZE)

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
        split, seeds = self.seed_splits.seeds(options.get("split"), options.get("episodes"), DEFAULT_EPISODES)
        return [
            EpisodeSpec("metaworld", bank, f"{task}/{split}/{seed}", HORIZON, task, seed, {"task": task, "split": split})
            for task in self.tasks(bank)
            for seed in seeds
        ]

    def make_env(self, spec: EpisodeSpec) -> MetaWorldEnv:
        return MetaWorldEnv(spec)

    def preload(self) -> None:
        """Import MetaWorld (0.3-0.4 s) and its scripted policies, once, in a process about to
        fork episode workers (``kintsugi.backends``): the workers of both arms inherit them."""
        import warnings

        from .env import _metaworld

        _metaworld()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import metaworld.policies  # noqa: F401

    def default_kb(self) -> str | None:
        return repo_kb("metaworld", "metaworld.kb")

    def baselines(self) -> Mapping[str, Any]:
        from .baseline import scripted

        return {"scripted": scripted}


DOMAIN = MetaWorldDomain
