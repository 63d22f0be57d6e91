"""Peer baseline: uniformly random actions (the floor of the task).

Each step draws one float32 hand position from U[0, 1] (a generator seeded by the episode's
seed and task index, so runs repeat), through the same environment, horizon and success
signal as the KB policy. It shows how much of cover the hand regions and the placement
rules leave to chance.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from kintsugi.domain import EpisodeSpec, PrimitiveCall


def random_actions(spec: EpisodeSpec, *, make_env: Callable[[EpisodeSpec], Any], scale: int) -> dict:
    t0 = time.perf_counter()
    env = make_env(spec)
    env.reset()
    rng = np.random.default_rng([int(spec.seed or 0), int(spec.params.get("task", 0))])
    success, steps = False, 0
    for _ in range(spec.horizon):
        x = int(np.float32(rng.uniform()) * scale)
        r = env.execute((PrimitiveCall("move_hand", (x,)),))
        steps += 1
        if r.success:
            success = True
            break
        if r.done:
            break
    env.close()
    return {"episode_id": spec.episode_id, "family": spec.family, "success": success, "steps": steps, "wall_s": time.perf_counter() - t0}
