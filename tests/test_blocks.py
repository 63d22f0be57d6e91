"""Predicators ``blocks`` against the golden fixtures, and its KB policy.

For every fixture seed: the 50 test tasks equal the fixtures exactly; the predicates'
truth values equal the fixture atoms, both the Python predicates (the success signal) and
the KB's L1 predicates computed by clingo from the scaled integer S0 facts; the transition
function reproduces every fixture transition to 1e-9. Whole-bank rollouts are in
benchmarks/RESULTS.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from kintsugi.domain import EpisodeSpec, PrimitiveCall
from kintsugi.domains.predicators import common
from kintsugi.domains.predicators.blocks import BlocksDomain, world as W
from kintsugi.engine import Engine, State as EState
from kintsugi.errors import DomainError
from kintsugi.registry import get_domain
from kintsugi.runner import run_episode
from predicators_checks import FIXTURE_SEEDS, check_kb_atoms_along_kb_rollouts, check_tasks_and_atoms, check_transitions

ENV = "blocks"
SEEDS = common.fixture_seeds(ENV)


@pytest.fixture(scope="module")
def domain() -> BlocksDomain:
    return get_domain(ENV)


@pytest.fixture(scope="module")
def engine(domain) -> Engine:
    return Engine.from_file(domain.default_kb())


def test_fixtures_are_there():
    assert SEEDS == FIXTURE_SEEDS


@pytest.mark.parametrize("seed", SEEDS)
def test_tasks_and_atoms_equal_the_fixture(domain, engine, seed):
    check_tasks_and_atoms(domain, engine, W, seed)


@pytest.mark.parametrize("seed", SEEDS)
def test_transitions_reproduce_the_fixture(domain, engine, seed):
    changed = check_transitions(domain, engine, seed)
    assert len(changed) >= 10  # the oracle's picks, stacks and puts really move blocks


def test_goal_and_task_semantics(domain):
    for task in domain.tasks("test", 0):
        n = len(task.init.names("block"))
        assert n in (5, 6)
        assert len(task.goal) == n  # every block is in some goal pile
        assert not domain.model.goal_reached(task.goal, task.init)
    for task in domain.tasks("train", 0):
        assert len(task.init.names("block")) in (3, 4)


def _held_state():
    s = {f"block{i}": dict(pose_x=1.35, pose_y=0.5 + 0.2 * i, pose_z=0.2225, held=0.0, color_r=0.1, color_g=0.2, color_b=0.3) for i in range(2)}
    s["robby"] = dict(pose_x=W.f32(1.35), pose_y=0.75, pose_z=W.f32(0.7), fingers=1.0)
    s = W.step(s, [1.35, 0.5, 0.2225, 0.0])  # pick block0
    assert W.holding(s, "block0") and s["robby"]["fingers"] == 0.0
    return s


def test_put_on_table_counts_the_held_blocks_own_spot():
    s = _held_state()
    # within 0.09 in y of where block0 was picked up: a no-op (upstream tests its own xy too)
    assert W.step(s, [1.35, 0.55, 0.2225, 1.0]) == s
    # far from every block: put down, z stored as given
    down = W.step(s, [1.35, 1.05, 0.2, 1.0])
    assert not W.holding(down, "block0") and down["block0"]["pose_y"] == W.f32(1.05) and down["block0"]["pose_z"] == W.f32(0.2)
    # stacking snaps onto the block under (x, y)
    up = W.step(s, [1.35, W.f32(0.7), 0.3, 1.0])
    assert W.on(up, "block0", "block1") and up["block0"]["pose_y"] == 0.7


def test_actions_outside_the_box_are_clipped():
    assert W.clip_action([0.0, 5.0, -1.0, 2.0]) == (W.f32(1.325), W.f32(1.1), 0.0, 1.0)
    with pytest.raises(ValueError):
        W.clip_action([1.0, 2.0])


def test_banks_and_errors(domain):
    assert len(domain.episodes("test")) == 500
    assert len(domain.episodes("seed:3")) == 50 and domain.episodes("seed:3")[0].episode_id == "blocks/test/seed3/00"
    assert len(domain.episodes("train")) == 500
    for bad in ("seed:x", "nope", "seed:-1"):
        with pytest.raises(DomainError):
            domain.episodes(bad)
    with pytest.raises(DomainError):
        common.load_fixture(ENV, 99)


def test_one_task_solved_by_the_kb(domain, engine):
    spec = domain.episodes("seed:0")[1]
    rec = run_episode(engine, domain, spec, keep_log=False)
    assert rec.success and rec.error is None and 2 <= rec.steps <= 30


def test_skill_calls_become_float32_actions(domain):
    task = domain.task_of(domain.episodes("seed:0")[0])
    a = domain.model.action_from_calls((PrimitiveCall("place_at", (1350000, 750000, 222500)),), task.init)
    assert a.dtype == np.float32 and list(a) == [np.float32(1.35), np.float32(0.75), np.float32(0.2225), np.float32(1.0)]
    env = domain.make_env(EpisodeSpec(ENV, "seed:0", "x", 100, "seed0", 0, {"split": "test", "seed": 0, "task": 0}))
    env.reset()
    with pytest.raises(DomainError):
        env.execute((PrimitiveCall("fly", (1,)),))


def test_no_room_on_the_table_stacks_aside(domain, engine):
    """Five single blocks 0.16 apart in y leave no spot > 0.09 from all of them: the held
    block that belongs on the table goes onto a misplaced clear block instead."""
    model = domain.model
    d = {f"block{i}": dict(pose_x=1.35, pose_y=0.42 + 0.16 * i, pose_z=0.2225, held=0.0, color_r=0.5, color_g=0.5, color_b=0.5) for i in range(5)}
    d["block5"] = dict(pose_x=W.f32(1.35), pose_y=W.f32(0.58), pose_z=0.7, held=1.0, color_r=0.5, color_g=0.5, color_b=0.5)
    d["robby"] = dict(pose_x=W.f32(1.35), pose_y=0.75, pose_z=W.f32(0.7), fingers=0.0)
    state = W.step(W.copy_state(d), [1.35, 0.5, 0.2225, 1.0])
    assert state == d  # no spot on the table: upstream refuses the put
    from kintsugi.domains.predicators.blocks.env import to_atoms, to_state

    goal = to_atoms([("On", "block0", "block1"), ("OnTable", "block1"), ("OnTable", "block2"), ("OnTable", "block3"), ("OnTable", "block4"), ("OnTable", "block5")])
    s = to_state(d)
    dec = engine.decide(EState.of(model.s0_facts(s, goal)), trace=False)
    assert dec.rule_key == "L4.rule.StackAside" and dec.action == "stack(block5,block0)"
    nxt = model.transition(s, model.action_from_calls(dec.calls, s))
    assert model.holds(common.GroundAtom("On", (("block5", "block"), ("block0", "block"))), nxt)


@pytest.mark.slow
def test_every_test_task_is_solved(domain):
    from kintsugi.runner import run_bank

    specs = domain.episodes("test")
    recs = run_bank("blocks", specs, domain.default_kb(), workers=1, progress=False)
    assert sum(r.success for r in recs) == len(specs) == 500


def test_kb_atoms_agree_along_kb_rollouts(domain, engine):
    """Beyond the fixture states: every state the KB policy itself visits on a few tasks."""
    assert check_kb_atoms_along_kb_rollouts(domain, engine) >= 20
