"""Fast tests of the MetaWorld adapter (kintsugi.domains.metaworld) and its KB.

The simulator tests need ``metaworld`` (MuJoCo); they are skipped without it. No
rendering anywhere. Long rollouts over whole banks live in benchmarks/metaworld.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kintsugi.domain import EpisodeSpec, PrimitiveCall
from kintsugi.domains.metaworld import MT10, MT50, observation as O, skills as S, tasks as T
from kintsugi.domains.metaworld.domain import MetaWorldDomain
from kintsugi.engine import Engine, State
from kintsugi.errors import DomainError
from kintsugi.registry import get_domain


@pytest.fixture(scope="module")
def domain() -> MetaWorldDomain:
    return MetaWorldDomain()


@pytest.fixture(scope="module")
def engine(root_module) -> Engine:
    return Engine.from_file(root_module / "kb" / "metaworld" / "metaworld.kb")


@pytest.fixture(scope="module")
def root_module():
    from pathlib import Path

    return Path(__file__).resolve().parents[1]


def _obs(hand=(0.0, 0.6, 0.2), opening=1.0, obj1=(0.0, 0.7, 0.02), q1=(1.0, 0.0, 0.0, 0.0), obj2=(0.0, 0.0, 0.0), q2=(0.0, 0.0, 0.0, 0.0), goal=(0.1, 0.8, 0.2)):
    first = [*hand, opening, *obj1, *q1, *obj2, *q2]
    return np.array(first + first + list(goal), dtype=float)


# --------------------------------------------------------------------------- registry and banks


def test_registry_finds_the_domain():
    d = get_domain("metaworld")
    assert d.name == "metaworld"
    assert {"mt10", "mt50"} <= set(d.banks())


def test_bank_sizes_and_episode_ids(domain):
    specs = domain.episodes("mt10", episodes=3)
    assert len(specs) == 30
    assert [s.family for s in specs[:3]] == ["reach-v3"] * 3
    assert specs[0].episode_id == "reach-v3/train/0" and specs[0].horizon == 500
    assert len(domain.episodes("mt50", episodes=2)) == 100
    assert len(domain.episodes("mt10")) == 10 * T.DEFAULT_EPISODES


def test_single_task_banks_accept_every_spelling(domain):
    for name in ("pick-place-v3", "pick_place_v3", "pick-place"):
        (spec,) = domain.episodes(name, episodes=1)
        assert spec.family == "pick-place-v3"
    with pytest.raises(DomainError):
        domain.episodes("no-such-task")
    with pytest.raises(DomainError):
        domain.episodes("mt10", split="test")
    with pytest.raises(DomainError):
        domain.episodes("mt10", episodes=0)


def test_train_and_heldout_seeds_are_disjoint(domain):
    n = 200
    train = {(s.family, s.seed) for s in domain.episodes("mt50", split="train", episodes=n)}
    held = {(s.family, s.seed) for s in domain.episodes("mt50", split="heldout", episodes=n)}
    assert not train & held
    assert {s for _, s in train} == set(range(0, n))
    assert {s for _, s in held} == set(range(T.HELDOUT_BASE, T.HELDOUT_BASE + n))
    # disjoint for every allowed size: the largest train seed is below the first heldout seed
    assert T.TRAIN_BASE + T.SPLIT_SIZE <= T.HELDOUT_BASE


def test_task_lists_match_metaworld():
    mw = pytest.importorskip("metaworld")
    assert tuple(mw.env_dict.MT10_V3) == MT10
    assert tuple(mw.env_dict.MT50_V3) == MT50


# --------------------------------------------------------------------------- S0: naming and quantization


def test_observation_fields_are_named():
    obs = _obs(hand=(0.1, 0.2, 0.3), opening=0.5, obj1=(0.4, 0.5, 0.6), obj2=(0.7, 0.8, 0.9), goal=(-0.1, -0.2, -0.3))
    n = O.named(obs)
    assert n["hand"] == (0.1, 0.2, 0.3)
    assert n["opening"] == (0.5,)
    assert n["obj1"] == (0.4, 0.5, 0.6) and n["obj1_quat"] == (1.0, 0.0, 0.0, 0.0)
    assert n["obj2"] == (0.7, 0.8, 0.9)
    assert n["goal"] == (-0.1, -0.2, -0.3)
    with pytest.raises(ValueError):
        O.named(obs[:20])


def test_raw_facts_are_integer_millimetres():
    obs = _obs(hand=(0.0123, -0.4567, 0.2), opening=0.734, obj1=(0.0, 0.7, 0.02), q1=(0.7071, 0.0, 0.0, -0.7071))
    facts = O.raw_facts(obs, "pick_place_v3")
    assert ("task_name", "pick_place_v3") in facts
    assert ("pos", "hand", "x", 10) in facts  # 12.3 mm -> 10
    assert ("pos", "hand", "y", -455) in facts  # -456.7 mm -> -455
    assert ("pos", "goal", "z", 200) in facts
    assert ("quat", "obj1", "qw", 700) in facts and ("quat", "obj1", "qz", -700) in facts
    assert ("opening", 75) in facts
    assert len(facts) == 1 + 4 * 3 + 2 * 4 + 1
    assert all(isinstance(v, int) for f in facts for v in f[1:] if not isinstance(v, str))


def test_quantize_rounds_to_the_step_without_negative_zero():
    assert O.quantize(12.4, 5) == 10 and O.quantize(12.5, 5) == 15 and O.quantize(-12.6, 5) == -15
    assert O.quantize(-1.0, 5) == 0 and str(O.quantize(-1.0, 5)) == "0"
    assert O.quantize(0.0, 5) == 0


def test_nearby_observations_share_a_state():
    a = O.raw_facts(_obs(hand=(0.0101, 0.6, 0.2)), "reach_v3")
    b = O.raw_facts(_obs(hand=(0.0112, 0.6012, 0.2009)), "reach_v3")
    assert a == b  # a 1 mm jitter is the same symbolic state: the decision cache hits
    c = O.raw_facts(_obs(hand=(0.0201, 0.6, 0.2)), "reach_v3")
    assert a != c


# --------------------------------------------------------------------------- skills


def test_move_to_is_a_clipped_proportional_controller():
    c = S.Controller()
    a = c.action((PrimitiveCall("move_to", (100, 600, 200, 10)), PrimitiveCall("grip", (100,))), hand=(0.0, 0.6, 0.21))
    assert a.shape == (4,) and a.dtype == np.float32
    assert a[0] == pytest.approx(1.0)  # 10 * 0.1 m
    assert a[1] == pytest.approx(0.0)
    assert a[2] == pytest.approx(-0.1)
    assert a[3] == pytest.approx(1.0)
    far = c.action((PrimitiveCall("move_to", (-900, 600, 200, 25)),), hand=(0.0, 0.6, 0.2))
    assert far[0] == pytest.approx(-1.0)
    assert far[3] == pytest.approx(1.0)  # the effort is latched


def test_push_along_hold_and_grip():
    c = S.Controller()
    a = c.action((PrimitiveCall("push_along", (0, 3, 4, 50)),), hand=(0.0, 0.0, 0.0))
    assert a[:3] == pytest.approx([0.0, 0.3, 0.4])
    assert a[3] == pytest.approx(-1.0)  # open at reset
    b = c.action((PrimitiveCall("hold", ()), PrimitiveCall("grip", (-40,))), hand=(0.3, 0.3, 0.3))
    assert b[:3] == pytest.approx([0.0, 0.0, 0.0]) and b[3] == pytest.approx(-0.4)
    with pytest.raises(DomainError):
        c.action((PrimitiveCall("teleport", (1, 2, 3)),), hand=(0, 0, 0))
    with pytest.raises(DomainError):
        c.action((PrimitiveCall("grip", ("hard",)),), hand=(0, 0, 0))


# --------------------------------------------------------------------------- the KB


def test_kb_binds_continuous_skills_to_kb_targets(engine):
    # pick-place, first observation: hover above the puck with the fingers open
    facts = O.raw_facts(_obs(obj1=(-0.012, 0.689, 0.02), goal=(-0.023, 0.879, 0.182)), "pick_place_v3")
    d = engine.decide(State.of(facts, ()))
    assert d.status == "action" and d.action == "open_reach(hover)"
    assert d.rule_key == "L7.task.pick_family"
    (move, grip) = d.calls
    assert move.name == "move_to" and all(isinstance(v, int) for v in move.args)
    x, y, z, gain = move.args
    assert (x, y) == (-10, 690) and z == 20 + 100  # the KB's hover point: 10 cm above the puck
    assert grip == PrimitiveCall("grip", (-100,))
    # the trace names KB entries down to the S0 facts
    keys = {n.key for n in d.trace.walk()}
    assert "L0.target.where" in keys and "S0.raw.pos" in keys


def test_every_mt50_task_has_a_policy(engine):
    """A plausible first observation of each task gets an action (no task is left without a schema)."""
    for task in MT50:
        facts = O.raw_facts(_obs(obj1=(0.0, 0.65, 0.05), obj2=(0.2, 0.6, 0.13), goal=(0.05, 0.8, 0.15)), T.task_const(task))
        d = engine.decide(State.of(facts, ()))
        assert d.status == "action", f"{task}: {d.status}"
        assert d.calls and d.calls[0].name in S.PRIMITIVES


def test_decisions_repeat_from_the_cache(engine):
    facts = O.raw_facts(_obs(), "reach_v3")
    engine.decide(State.of(facts, ()))
    hits = engine.stats["cache_hits"]
    engine.decide(State.of(O.raw_facts(_obs(hand=(0.0005, 0.6004, 0.2)), "reach_v3"), ()))
    assert engine.stats["cache_hits"] == hits + 1


# --------------------------------------------------------------------------- the simulator


@pytest.fixture(scope="module")
def mw():
    return pytest.importorskip("metaworld")


def test_reused_environment_matches_a_fresh_one(mw):
    import warnings

    from kintsugi.domains.metaworld.env import seeded_env

    seeded_env("reach-v3", 3)  # build and use the process's environment once
    env = seeded_env("reach-v3", 11)
    o1, _ = env.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fresh = mw.ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE["reach-v3-goal-observable"](seed=11)
    o2, _ = fresh.reset()
    a = np.array([0.3, -0.2, 0.1, 1.0], dtype=np.float32)
    for _ in range(5):
        o1, *_ = env.step(a)
        o2, *_ = fresh.step(a)
    assert np.array_equal(o1, o2)
    fresh.close()


def test_reach_rollout_with_the_kb_succeeds(mw, domain, engine):
    from kintsugi.runner import run_episode

    (spec,) = domain.episodes("reach-v3", split="heldout", episodes=1)
    rec = run_episode(engine, domain, spec)
    assert rec.success and rec.steps < 100 and rec.error is None


def test_few_steps_of_pick_place_move_toward_the_puck(mw, domain, engine):
    (spec,) = domain.episodes("pick-place-v3", episodes=1)
    env = domain.make_env(spec)
    obs = env.reset()
    n0 = O.named(env.obs)
    prev: tuple = ()
    actions = []
    for _ in range(15):
        d = engine.decide(State.of(obs.facts, prev))
        assert d.status == "action"
        actions.append(d.action)
        res = env.execute(d.calls)
        prev, obs = d.fields, res.observation
    n1 = O.named(env.obs)
    before = math.dist(n0["hand"][:2], n0["obj1"][:2])
    after = math.dist(n1["hand"][:2], n1["obj1"][:2])
    assert after < before
    assert actions[0] == "open_reach(hover)"
    env.close()


def test_scripted_baseline_runs_the_same_episode(mw, domain):
    (spec,) = domain.episodes("reach-v3", episodes=1)
    rec = domain.baselines()["scripted"](spec)
    assert set(rec) == {"episode_id", "family", "success", "steps", "wall_s"}
    assert rec["episode_id"] == spec.episode_id and rec["success"]


def test_observations_and_their_log_lines(mw, domain, engine):
    """The adapter's observation is raw_facts() of the vector, and its text (rendered when
    first read) describe() of the vector at that step; a reported episode's step log has
    every step's text."""
    from kintsugi.runner import run_episode

    (spec,) = domain.episodes("reach-v3", episodes=1)
    env = domain.make_env(spec)
    obs = env.reset()
    texts = []
    for _ in range(3):
        vec = env.obs.copy()
        assert obs.facts == O.raw_facts(vec, "reach_v3")
        texts.append(O.describe(vec))
        d = engine.decide(State.of(obs.facts, ()))
        obs = env.execute(d.calls).observation
    env.close()
    rec = run_episode(engine, domain, spec, save_traces="all")
    assert rec.success and len(rec.steps_log) == rec.steps
    assert [s["observation"] for s in rec.steps_log[:1]] == texts[:1]
    assert all(s["observation"].startswith("hand (") for s in rec.steps_log)
    assert list(rec.steps_log[0])[:3] == ["step", "status", "observation"]
