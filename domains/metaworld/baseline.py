"""Peer baseline: MetaWorld's own scripted policies (``metaworld.policies``).

Run on the very environments, seeds and horizon of the KB policy (same reseeded
environment, success = ``info["success"]`` at any step). These hand-written
policies read the observation vector only, like the KB.
"""

from __future__ import annotations

import time
import warnings

from kintsugi.domain import EpisodeSpec

from .env import seeded_env
from .tasks import HORIZON


def scripted(spec: EpisodeSpec) -> dict:
    t0 = time.perf_counter()
    task = str(spec.params.get("task", spec.family))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from metaworld.policies import ENV_POLICY_MAP

        policy = ENV_POLICY_MAP[task]()
        env = seeded_env(task, int(spec.seed or 0))
        obs, _ = env.reset()
        success, steps = False, 0
        for _ in range(min(spec.horizon, HORIZON)):
            obs, _r, terminated, truncated, info = env.step(policy.get_action(obs))
            steps += 1
            if info.get("success"):
                success = True
                break
            if terminated or truncated:
                break
    return {"episode_id": spec.episode_id, "family": spec.family, "success": success, "steps": steps, "wall_s": time.perf_counter() - t0}
