"""The episode, the domain and the KB view every Predicators family shares, over the
structures of :mod:`.common` (states, atoms, :class:`~.common.EnvModel`, fixtures).

:class:`PredicatorsEnv` plays one episode of a model's pure transition;
:class:`PredicatorsDomain` gives a model its banks, splits, episodes, environments and
fixture-format descriptions (a family's ``domain.py`` subclasses it); :func:`kb_atoms`
reads the model's predicates back from a KB, for checking the KB against upstream.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Any, ClassVar, Iterable, Mapping

import numpy as np

from kintsugi.domain import BankOptions, Domain, EpisodeSpec, Observation, PrimitiveCall, Split, StepResult
from kintsugi.errors import DomainError

from .common import NUM_TASKS, SPLITS, TEST_SEED_OFFSET, TEST_SEEDS, EnvModel, EnvironmentFailure, GroundAtom, State, Task, snake


# ----------------------------------------------------------------------------- env


class PredicatorsEnv:
    """One episode over a model's pure transition: horizon, success = every goal atom holds."""

    def __init__(self, model: EnvModel, spec: EpisodeSpec, task: Task):
        self.model = model
        self.spec = spec
        self.task = task
        self.state: State | None = None
        self.steps = 0

    def observe(self, state: State) -> Observation:
        return Observation(self.model.s0_facts(state, self.task.goal), self.model.describe_state(state))

    def reset_state(self) -> State:
        return self.task.init

    def step_state(self, state: State, calls: tuple[PrimitiveCall, ...]) -> State:
        self.model.check_calls(calls)
        action = self.model.check_action(self.model.action_from_calls(calls, state))
        return self.model.transition(state, action)

    def reset(self) -> Observation:
        self.state = self.reset_state()
        self.steps = 0
        return self.observe(self.state)

    def execute(self, calls: tuple[PrimitiveCall, ...]) -> StepResult:
        if self.state is None:
            raise DomainError("execute() before reset()")
        self.steps += 1
        try:
            nxt = self.step_state(self.state, calls)
        except EnvironmentFailure as e:
            return StepResult(self.observe(self.state), 0.0, True, False, True, f"environment failure: {e}")
        noop = nxt.allclose(self.state, atol=0.0)
        self.state = nxt
        success = self.model.goal_reached(self.task.goal, nxt)
        done = success or self.steps >= self.spec.horizon
        return StepResult(self.observe(nxt), 1.0 if success else 0.0, done, success, False, "no-op" if noop else "")

    def close(self) -> None:
        self.state = None


# ----------------------------------------------------------------------------- domain


def parse_seeds(text: str) -> list[int]:
    """``"3"`` -> [3]; ``"0-9"`` -> [0..9]; DomainError otherwise."""
    m = re.fullmatch(r"(\d+)(?:-(\d+))?", text.strip())
    if not m:
        raise DomainError(f"bad seed {text!r} (use a non-negative integer S or a range A-B)")
    a = int(m.group(1))
    b = int(m.group(2)) if m.group(2) is not None else a
    if b < a or b - a >= 10000:
        raise DomainError(f"bad seed range {text!r}")
    return list(range(a, b + 1))


class PredicatorsDomain(Domain):
    """Banks, episodes, environments and fixture-format descriptions for one model."""

    model: ClassVar[EnvModel]
    horizon: ClassVar[int] = 100
    #: path of the default KB under ``kb/``
    kb_path: ClassVar[tuple[str, ...]] = ()
    env_class: ClassVar[type] = PredicatorsEnv

    @property
    def fixture_env(self) -> str:
        return self.name

    def banks(self) -> Mapping[str, str]:
        return {
            "test": "upstream's 50 test tasks of seeds 0-9 (500 episodes)",
            "seed:S": "the 50 test tasks of seed S (also seed:A-B)",
            "train": "upstream's 50 training tasks of seeds 0-9 (also train:S, train:A-B)",
        }

    def split_seeds(self, bank: str) -> tuple[str, list[int]]:
        if bank == "test":
            return "test", list(TEST_SEEDS)
        if bank == "train":
            return "train", list(TEST_SEEDS)
        head, sep, rest = bank.partition(":")
        if sep and head == "seed":
            return "test", parse_seeds(rest)
        if sep and head == "train":
            return "train", parse_seeds(rest)
        raise DomainError(f"unknown {self.name} bank {bank!r} (banks: test, seed:S, seed:A-B, train, train:S)")

    @functools.lru_cache(maxsize=64)
    def tasks(self, split: str, seed: int, num: int = NUM_TASKS) -> tuple[Task, ...]:
        """Upstream's tasks: test from ``default_rng(seed + 10000)``, train from ``default_rng(seed)``."""
        if split not in SPLITS:
            raise DomainError(f"unknown split {split!r}")
        if not isinstance(seed, int) or seed < 0:
            raise DomainError(f"bad seed {seed!r}")
        rng = np.random.default_rng(seed + TEST_SEED_OFFSET if split == "test" else seed)
        return tuple(self.model.generate_tasks(rng, num, split))

    def episodes(self, bank: str, **options: Any) -> list[EpisodeSpec]:
        split, seeds = self.split_seeds(bank)
        n = options.get("episodes")
        n = NUM_TASKS if n is None else int(n)
        if not 1 <= n <= 1000:
            raise DomainError(f"episodes per seed must be in 1..1000, got {n}")
        fam = "seed" if split == "test" else "train-seed"
        return [
            EpisodeSpec(self.name, bank, f"{self.name}/{split}/seed{s}/{k:02d}", self.horizon, f"{fam}{s}", s, {"split": split, "seed": s, "task": k, "num": max(n, NUM_TASKS)})
            for s in seeds
            for k in range(n)
        ]

    def task_of(self, spec: EpisodeSpec) -> Task:
        p = spec.params
        try:
            split, seed, k = str(p["split"]), int(p["seed"]), int(p["task"])
        except (KeyError, TypeError, ValueError):
            raise DomainError(f"episode {spec.episode_id}: params need split, seed and task") from None
        tasks = self.tasks(split, seed, int(p.get("num", NUM_TASKS)))
        if not 0 <= k < len(tasks):
            raise DomainError(f"episode {spec.episode_id}: no task {k}")
        return tasks[k]

    def splits(self) -> Mapping[str, Split]:
        return {
            "train": Split("train", "train", "upstream's training tasks, default_rng(S) (banks train, train:S): develop here"),
            "test": Split("test", "heldout", f"upstream's test tasks, default_rng(S + {TEST_SEED_OFFSET}) (banks test, seed:S): report only"),
        }

    def split_of(self, bank: str, options: BankOptions = BankOptions()) -> str:
        return self.split_seeds(bank)[0]

    def make_env(self, spec: EpisodeSpec) -> PredicatorsEnv:
        return self.env_class(self.model, spec, self.task_of(spec))

    def describe(self, spec: EpisodeSpec) -> dict:
        """The episode in the fixtures' format: ``objects``, ``goal``, ``init_atoms``."""
        task = self.task_of(spec)
        out = {"episode_id": spec.episode_id, "split": spec.params["split"], "seed": spec.seed, "task_idx": spec.params["task"]}
        out.update(task.init.to_json())
        out["goal"] = [str(a) for a in task.goal]
        out["init_atoms"] = self.model.abstract(task.init)
        return out

    def default_kb(self) -> str | None:
        if not self.kb_path:
            return None
        for base in (Path(__file__).resolve().parents[2], Path.cwd()):
            p = base.joinpath("kb", *self.kb_path)
            if p.exists():
                return str(p)
        return None


# ----------------------------------------------------------------------------- KB view


def kb_atoms(engine: Any, model: EnvModel, state: State, goal: Iterable[GroundAtom] = ()) -> list[str]:
    """The model's predicates as the KB computes them (L1 ``snake(P)`` of the same arity,
    e.g. ``Covers`` -> ``covers/2``, ``HandEmpty`` -> ``hand_empty/0``) on the S0 facts of
    ``state``, as sorted fixture-format strings; for checking the KB against upstream."""
    from kintsugi.engine import fact_to_asp

    ctl = engine._ground("\n".join(fact_to_asp(f) + "." for f in model.s0_facts(state, goal)))
    wanted = {(snake(p.name), len(p.arg_types)): p for p in model.predicates}
    out = []
    for a in ctl.symbolic_atoms:
        if not a.is_fact:
            continue
        sym = a.symbol
        p = wanted.get((sym.name, len(sym.arguments)))
        if p is None:
            continue
        names = tuple(str(x) for x in sym.arguments)
        out.append(str(GroundAtom(p.name, tuple(zip(names, p.arg_types)))))
    return sorted(out)
