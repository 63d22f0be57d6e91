"""Fixture checks shared by the Predicators family tests (test_blocks.py, test_painting.py).

Each check takes the domain, a KB engine and a fixture seed and asserts what the golden
fixtures of ``shared/data/predicators/<env>/seed<S>.json`` say: the test tasks, the atoms
that hold (Python predicates, the rule module's own ``atoms`` and the KB's L1 predicates
computed by clingo from the scaled integer S0 facts), and every transition to 1e-9.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from kintsugi.domains.predicators import common
from kintsugi.domains.predicators import base as B
from kintsugi.engine import State as EState

#: the seeds the fixtures ship for every family
FIXTURE_SEEDS = [0, 1, 2, 3, 4]


def check_tasks_and_atoms(domain: B.PredicatorsDomain, engine: Any, world: ModuleType, seed: int) -> None:
    """The 50 test tasks of ``seed`` describe as the fixture does, and their initial atoms
    equal the fixture's: by the domain's description, by ``world.atoms`` on the fixture's
    own state, and by the KB."""
    fx = common.load_fixture(domain.name, seed)
    specs = domain.episodes(f"seed:{seed}")
    assert len(specs) == len(fx["tasks"]) == 50
    for k, spec in enumerate(specs):
        d = domain.describe(spec)
        assert d["objects"] == fx["tasks"][k]["objects"], (seed, k)
        assert d["goal"] == fx["tasks"][k]["goal"], (seed, k)
        assert d["init_atoms"] == fx["init_atoms"][k], (seed, k)
        assert world.atoms(common.feature_dicts(domain.model.state_from_json(fx["tasks"][k]))) == fx["init_atoms"][k], (seed, k)
        task = domain.task_of(spec)
        assert B.kb_atoms(engine, domain.model, task.init, task.goal) == fx["init_atoms"][k], (seed, k)


def check_transitions(domain: B.PredicatorsDomain, engine: Any, seed: int) -> list[tuple[common.State, np.ndarray]]:
    """Every fixture transition of ``seed`` (50 of them) reproduced to 1e-9, with the KB's
    predicates equal to the Python ones on both states. Returns the ``(state, action)`` pairs
    whose transition changed the state, for the caller's own coverage check."""
    fx = common.load_fixture(domain.name, seed)
    model = domain.model
    trans = fx["transitions"] + fx["extra_transitions"]
    assert len(trans) == 50
    changed = []
    for t in trans:
        s = model.state_from_json(t["state"])
        assert t["action_dtype"] == "float32" and t.get("exception") is None
        action = np.array(t["action"], dtype=np.float32)
        nxt = model.transition(s, action)
        want = model.state_from_json(t["next_state"])
        assert nxt.allclose(want, atol=1e-9), (seed, t["source"], t["step"], nxt.max_abs_diff(want))
        if not want.allclose(s, atol=0.0):
            changed.append((s, action))
        # the KB's predicates agree with the Python ones on every state the fixture shows
        for st in (s, want):
            assert B.kb_atoms(engine, model, st) == model.abstract(st)
    return changed


def check_kb_atoms_along_kb_rollouts(domain: B.PredicatorsDomain, engine: Any, bank: str = "seed:2", episodes: int = 4, steps: int = 40) -> int:
    """Beyond the fixture states: the KB's predicates equal the Python ones on every state
    the KB policy itself visits on the first ``episodes`` tasks of ``bank``, and each of those
    episodes ends solved. Returns the number of states checked."""
    model, seen = domain.model, 0
    for spec in domain.episodes(bank)[:episodes]:
        env = domain.make_env(spec)
        obs, prev = env.reset(), ()
        for _ in range(steps):
            assert B.kb_atoms(engine, model, env.state) == model.abstract(env.state)
            seen += 1
            d = engine.decide(EState.of(obs.facts, prev), trace=False)
            r = env.execute(d.calls)
            obs, prev = r.observation, d.fields
            if r.done:
                assert r.success, spec.episode_id
                assert B.kb_atoms(engine, model, env.state) == model.abstract(env.state)
                break
        else:
            raise AssertionError(f"{spec.episode_id}: not solved in {steps} steps")
    return seen
