"""RoboSuite environments for one process: built once per task, reseeded per episode.

Building a robosuite environment compiles its MuJoCo model (1-5 s, and the first one in
a process also pays numba's compilation, 10-25 s), so each process keeps the
environments it built (``hard_reset=False``: a reset re-initialises the same model).
An episode of task ``t`` with seed ``s`` is: the task's environment, its random
generator set to ``numpy.random.default_rng(s)`` (in place: the placement samplers share
that generator), then ``reset()``. Same seed, same episode, whatever ran before in the
process and whatever the process's hash seed (tested; see :class:`SortedChoice`). Success is ``env._check_success()`` after any step.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import warnings
from collections import OrderedDict
from typing import Any

from kintsugi.domain import EpisodeSpec, Observation, PrimitiveCall, StepResult
from kintsugi.errors import DomainError

from .observation import DEFAULT_Q, Quantization, describe, raw_facts
from .skills import Controller
from .tasks import CONTROLLER, ENV_KWARGS, HORIZON, MAX_SEED, ROBOT, TASKS

_CACHE: "OrderedDict[str, Any]" = OrderedDict()
#: environments kept per process (a bank runs its tasks one after the other, so two suffice;
#: each holds a MuJoCo model and its data, and many of them exhaust a worker's memory)
CACHE_SIZE = 2


def robosuite_module():
    """Import robosuite quietly; DomainError (exit 5) when it is not installed."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            import robosuite
            from robosuite.controllers import load_composite_controller_config  # noqa: F401
    except ImportError as e:
        raise DomainError(f"robosuite is not installed ({e}); pip install -e '.[robosuite]' (robosuite==1.5.2, mujoco==3.3.0)") from None
    for name in ("robosuite", "robosuite_logs"):
        logging.getLogger(name).setLevel(logging.ERROR)
    return robosuite


def raw_env(task: str) -> Any:
    """The process's robosuite environment for ``task`` (built on first use, then reused)."""
    env = _CACHE.get(task)
    if env is not None:
        _CACHE.move_to_end(task)
        return env
    if task not in TASKS:
        raise DomainError(f"robosuite has no task {task!r} in this adapter (tasks: {', '.join(TASKS)})")
    suite = robosuite_module()
    from robosuite.controllers import load_composite_controller_config

    def build():
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            config = load_composite_controller_config(controller=CONTROLLER, robot=ROBOT)
            return suite.make(TASKS[task], robots=ROBOT, controller_configs=config, seed=0, **ENV_KWARGS)

    try:
        env = build()
    except ValueError as e:  # MuJoCo could not allocate its data: free the cached models once, retry
        if "allocate" not in str(e):
            raise
        clear_cache()
        env = build()
    _CACHE[task] = env
    while len(_CACHE) > CACHE_SIZE:
        _, old = _CACHE.popitem(last=False)
        old.close()
    return env


def clear_cache() -> None:
    """Close every environment this process keeps."""
    import gc

    while _CACHE:
        _, old = _CACHE.popitem(last=False)
        old.close()
    gc.collect()


def check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise DomainError(f"a robosuite seed is an integer in 0..{MAX_SEED}, got {seed!r}")
    return seed


def seeded_reset(task: str, seed: int) -> tuple[Any, dict]:
    """The task's environment reset for ``seed``, and its first observation dict."""
    import numpy as np

    env = raw_env(task)
    rng = env.rng
    rng.bit_generator.state = np.random.default_rng(check_seed(seed)).bit_generator.state
    env.rng = SortedChoice(rng)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obs = env.reset()
    finally:
        env.rng = rng
    return env, obs


class SortedChoice:
    """The environment's generator during ``reset()``, choosing among names in sorted order.

    robosuite's single-object tasks (PickPlaceSingle, NutAssemblySingle) pick their object
    with ``rng.choice(list(names))`` where ``names`` is a set of strings, whose order follows
    the process's string-hash seed: the same episode seed gave a different object in another
    process. Choosing from the sorted names draws the same index from the same generator,
    so the object is a function of the episode seed alone. Everything else goes to the
    generator itself (its state is shared: this object holds no state of its own)."""

    def __init__(self, rng: Any):
        self._rng = rng

    def choice(self, a: Any, *args: Any, **kwargs: Any) -> Any:
        if isinstance(a, (list, tuple)) and a and all(isinstance(x, str) for x in a):
            a = sorted(a)
        return self._rng.choice(a, *args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rng, name)


class RoboSuiteEnv:
    """One episode: reset -> S0 facts; execute(ground skill calls) -> one simulator step."""

    def __init__(self, spec: EpisodeSpec, quant: Quantization = DEFAULT_Q):
        self.spec = spec
        self.task = str(spec.params.get("task", spec.family))
        if self.task not in TASKS:
            raise DomainError(f"robosuite has no task {self.task!r} in this adapter (tasks: {', '.join(TASKS)})")
        self.seed = check_seed(spec.seed)
        self.quant = quant
        self.controller = Controller(has_gripper=self.task != "wipe")
        self.env: Any = None
        self.obs: dict | None = None
        self.steps = 0

    def _observation(self, obs) -> Observation:
        return Observation(raw_facts(obs, self.task, self.quant), describe(obs))

    def reset(self) -> Observation:
        self.env, self.obs = seeded_reset(self.task, self.seed)
        self.steps = 0
        self.controller.reset(self.obs["robot0_eef_quat"])
        return self._observation(self.obs)

    def execute(self, calls: tuple[PrimitiveCall, ...]) -> StepResult:
        if self.env is None or self.obs is None:
            raise DomainError("execute() before reset()")
        action = self.controller.action(calls, self.obs)
        obs, reward, _done, _info = self.env.step(action)
        self.obs = obs
        self.steps += 1
        success = bool(self.env._check_success())
        done = self.steps >= min(self.spec.horizon, HORIZON)
        return StepResult(self._observation(obs), float(reward), done, success, False, "")

    def close(self) -> None:
        # the MuJoCo environment stays in the process cache for the next episode of the task
        self.env = None
        self.obs = None
