"""MetaWorld environments for one process: built once per task, reseeded per episode.

Building a MetaWorld environment compiles its MuJoCo model (~0.3 s, ten times a
scripted episode), so each process keeps the last few environments it built and
re-initialises them for a new seed exactly as the goal-observable constructor does
(``np.random.seed(s)``, one reset with unfrozen randomisation, freeze, ``env.seed(s)``),
after clearing MuJoCo's data. Trajectories are bit-identical to a freshly constructed
``ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[...](seed=s)`` (checked in tests/test_metaworld.py).
The caller's global NumPy random state is saved and restored around it.
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from typing import Any

from kintsugi.domain import EpisodeSpec, Observation, PrimitiveCall, StepResult
from kintsugi.errors import DomainError

from .observation import DEFAULT_Q, OBS_DIM, Quantization, _floats, describe_floats, facts_of
from .skills import Controller
from .tasks import HORIZON, task_const

_CACHE: "OrderedDict[str, Any]" = OrderedDict()
CACHE_SIZE = 4


def _metaworld():
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import metaworld  # noqa: F401
    except ImportError as e:  # pragma: no cover - depends on the install
        raise DomainError(f"metaworld is not installed ({e}); pip install metaworld==3.1.1") from None
    return metaworld


def raw_env(task: str) -> Any:
    """The process's environment for ``task`` (built on first use, then reused)."""
    env = _CACHE.get(task)
    if env is not None:
        _CACHE.move_to_end(task)
        return env
    mw = _metaworld()
    key = f"{task}-goal-observable"
    cls = mw.ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE.get(key)
    if cls is None:
        raise DomainError(f"metaworld has no task {task!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = cls(seed=0)
    _CACHE[task] = env
    while len(_CACHE) > CACHE_SIZE:
        _, old = _CACHE.popitem(last=False)
        old.close()
    return env


def seeded_env(task: str, seed: int) -> Any:
    """The environment of ``task`` initialised for ``seed``, as ``GoalObservable(seed=seed)`` would be."""
    import mujoco
    import numpy as np

    env = raw_env(task)
    state = np.random.get_state()
    try:
        np.random.seed(seed)
        env._freeze_rand_vec = False
        mujoco.mj_resetData(env.model, env.data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env.reset()
        env._freeze_rand_vec = True
        env.seed(seed)
    finally:
        np.random.set_state(state)
    mujoco.mj_resetData(env.model, env.data)
    return env


class _Observation(Observation):
    """An :class:`Observation` whose log line (``text``) is rendered from the observation
    vector when first read: only the steps of a reported episode need it."""

    def __init__(self, facts: tuple, values: list) -> None:
        object.__setattr__(self, "facts", facts)
        object.__setattr__(self, "_values", values)  # the observation's floats (a list of its own)
        object.__setattr__(self, "_text", None)

    @property
    def text(self) -> str:  # type: ignore[override]
        t = self._text
        if t is None:
            t = describe_floats(self._values)
            object.__setattr__(self, "_text", t)
        return t


class MetaWorldEnv:
    """One episode: reset -> S0 facts; execute(ground skill calls) -> one simulator step."""

    def __init__(self, spec: EpisodeSpec, quant: Quantization = DEFAULT_Q):
        self.spec = spec
        self.task = str(spec.params.get("task", spec.family))
        self.const = task_const(self.task)
        self.quant = quant
        self.controller = Controller()
        self.env: Any = None
        self.obs = None
        self.steps = 0

    def _observation(self, obs) -> Observation:
        # raw_facts() and describe() of the observation, from one conversion to floats
        if len(obs) != OBS_DIM:
            raise ValueError(f"a MetaWorld observation has {OBS_DIM} numbers, got {len(obs)}")
        v = _floats(obs)
        return _Observation(facts_of(v, self.const, self.quant), v)

    def reset(self) -> Observation:
        self.env = seeded_env(self.task, int(self.spec.seed or 0))
        obs, _info = self.env.reset()
        self.obs = obs
        self.steps = 0
        self.controller.reset()
        return self._observation(obs)

    def execute(self, calls: tuple[PrimitiveCall, ...]) -> StepResult:
        if self.env is None or self.obs is None:
            raise DomainError("execute() before reset()")
        action = self.controller.action(calls, self.obs[0:3])
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.obs = obs
        self.steps += 1
        success = bool(info.get("success", 0.0))
        done = bool(terminated or truncated or self.steps >= min(self.spec.horizon, HORIZON))
        return StepResult(self._observation(obs), float(reward), done, success, False, "")

    def close(self) -> None:
        # the MuJoCo environment stays in the process cache for the next episode of the task
        self.env = None
        self.obs = None
