"""PRIVILEGED peer baseline: ALFWorld's own hand-coded expert (``HandCodedTWAgent``).

*** This baseline reads privileged information. ***  The expert decides from
the TextWorld engine's ground-truth ``facts`` (e.g. ``holds agent apple 1``,
``ishot apple 1``, ``inreceptacle ...``) and from the task parameters of the
ALFRED task folder name (``<type>-<Object>-<MRecep>-<Parent>-<scene>``), which
ALFWorld normally reads from ``traj_data.json``. The KB policy never sees
either: the policy adapter (:mod:`.env`) requests only ``won`` and
``admissible_commands``. Numbers from this baseline are a reference point (an
upper-ish bar from ALFWorld's authors), not a like-for-like competitor.

It is run exactly as ALFWorld's ``AlfredExpert`` wrapper runs it: the first
command is ``look``; afterwards the expert's command is sent when admissible,
else ``look``. Success is the game's ``won`` within the same 50-step horizon.
The expert uses :mod:`random` (ties, loops): it is seeded per episode.
"""

from __future__ import annotations

import contextlib
import io
import random
import time
import zlib
from pathlib import Path
from typing import Any

from kintsugi.domain import EpisodeSpec

from .data import parse_task_dir
from .env import import_textworld, load_game, preserve_argv
from .errors import DomainError

NAME = "handcoded_expert_privileged"
PRIVILEGED = True


def task_params_of(gamefile: str | Path) -> dict[str, Any]:
    """ALFRED ``pddl_params`` + ``task_type`` rebuilt from the task folder name (lower-cased as ALFWorld does)."""
    import alfworld.gen.constants as constants

    task_dir = Path(gamefile).parent.parent.name
    td = parse_task_dir(task_dir)
    is_look = td.task_type == "look_at_obj_in_light"
    raw = {
        "object_target": td.object_target,
        "parent_target": "" if is_look else td.parent_or_toggle,
        "toggle_target": td.parent_or_toggle if is_look else "",
        "mrecep_target": td.mrecep_target,
        "object_sliced": False,
        "task_type": td.task_type,
    }
    return {k: (v.lower() if isinstance(v, str) and v in constants.OBJECTS else v) for k, v in raw.items()}


def make_expert(gamefile: str | Path, max_steps: int):
    """A HandCodedTWAgent set up for one game without a traj_data.json on disk."""
    with contextlib.redirect_stdout(io.StringIO()):
        from alfworld.agents.expert import HandCodedTWAgent
    agent = HandCodedTWAgent(max_steps=max_steps)
    agent.task_params = task_params_of(gamefile)
    policy_class = agent.get_task_policy(agent.task_params)
    agent.policy = policy_class(agent.task_params, max_steps=max_steps)
    return agent


def run_baseline(spec: EpisodeSpec) -> dict[str, Any]:
    """Run the privileged expert on one episode: ``episode_id, family, success, steps, wall_s`` (+ details)."""
    from alfworld.agents.expert import HandCodedAgentFailed, HandCodedAgentTimeout

    t0 = time.perf_counter()
    gamefile = spec.params.get("gamefile")
    if not gamefile:
        raise DomainError(f"episode {spec.episode_id} has no 'gamefile' parameter")
    textworld, _, _, _ = import_textworld()
    # PRIVILEGED: facts are requested here and only here.
    infos_req = textworld.EnvInfos(won=True, admissible_commands=True, facts=True, extras=["gamefile"])
    env = load_game(gamefile, infos_req, spec.horizon)
    state = random.getstate()
    random.seed(zlib.crc32(spec.episode_id.encode()) if spec.seed is None else spec.seed)
    steps, won, error = 0, False, ""
    try:
        with preserve_argv():
            obs, infos = env.reset()
        agent = make_expert(gamefile, max_steps=10 * spec.horizon)
        agent.observe(obs)
        command = "look"
        while steps < spec.horizon:
            obs, score, done, infos = env.step(command)
            steps += 1
            won = bool(infos.get("won"))
            if done or won:
                break
            game_state = {"feedback": obs, "facts": infos["facts"], "admissible_commands": infos["admissible_commands"]}
            try:
                nxt = agent.act(game_state, 0, won, command)
            except (HandCodedAgentTimeout, HandCodedAgentFailed) as exc:
                error = type(exc).__name__
                nxt = "look"
            command = nxt if nxt in infos["admissible_commands"] else "look"
    finally:
        random.setstate(state)
        with contextlib.suppress(Exception):
            env.close()
    return {
        "episode_id": spec.episode_id,
        "family": spec.family,
        "success": won,
        "steps": steps,
        "wall_s": round(time.perf_counter() - t0, 3),
        "baseline": NAME,
        "privileged": PRIVILEGED,
        "expert_error": error,
    }

