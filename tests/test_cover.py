"""Predicators cover: fixture-exact tasks, predicates (Python and KB), transitions; the KB solves tasks."""

from __future__ import annotations

import numpy as np
import pytest

from kintsugi.domain import PrimitiveCall
from kintsugi.domains.predicators import common as C
from kintsugi.domains.predicators import base as B
from kintsugi.domains.predicators.cover import CoverDomain, CoverModel
from kintsugi.engine import Engine
from kintsugi.errors import DomainError
from kintsugi.registry import get_domain
from kintsugi.runner import run_episode

SEEDS = C.fixture_seeds("cover")
pytestmark = pytest.mark.skipif(not SEEDS, reason="cover fixtures not available")


@pytest.fixture(scope="module")
def domain() -> CoverDomain:
    return CoverDomain()


@pytest.fixture(scope="module")
def engine(domain) -> Engine:
    return Engine.from_file(domain.default_kb())


def _transitions(fx):
    return fx["transitions"] + fx["extra_transitions"]


def test_registry_and_banks(domain):
    d = get_domain("cover")
    assert isinstance(d, CoverDomain) and d.horizon == 100
    test = d.episodes("test")
    assert len(test) == 500 and {s.seed for s in test} == set(range(10))
    assert [s.episode_id for s in d.episodes("seed:3")][:2] == ["cover/test/seed3/00", "cover/test/seed3/01"]
    assert len(d.episodes("seed:2-4")) == 150 and len(d.episodes("train")) == 500
    with pytest.raises(DomainError):
        d.episodes("seed:x")


def test_meta_matches_the_fixture(domain):
    fx = C.load_fixture("cover", SEEDS[0])
    meta = fx["meta"]
    m = domain.model
    assert [{"name": t.name, "feature_names": list(t.features)} for t in m.types] == [{"name": t["name"], "feature_names": t["feature_names"]} for t in meta["types"]]
    assert [{"name": p.name, "arg_types": list(p.arg_types)} for p in m.predicates] == meta["predicates"]
    assert list(m.goal_predicates) == meta["goal_predicates"]
    assert list(m.action_space.low) == meta["action_space"]["low"] and list(m.action_space.high) == meta["action_space"]["high"]
    assert meta["cfg"]["horizon"] == domain.horizon


@pytest.mark.parametrize("seed", SEEDS)
def test_tasks_equal_the_fixture(domain, seed):
    fx = C.load_fixture("cover", seed)
    tasks = domain.tasks("test", seed)
    assert len(tasks) == len(fx["tasks"]) == 50
    for k, (task, ft) in enumerate(zip(tasks, fx["tasks"])):
        assert task.init.to_json()["objects"] == ft["objects"], f"seed {seed} task {k}"
        assert [str(a) for a in task.goal] == ft["goal"], f"seed {seed} task {k}"


@pytest.mark.parametrize("seed", SEEDS)
def test_python_predicates_equal_the_fixture_atoms(domain, seed):
    fx = C.load_fixture("cover", seed)
    for k, (task, atoms) in enumerate(zip(domain.tasks("test", seed), fx["init_atoms"])):
        assert domain.model.abstract(task.init) == atoms, f"seed {seed} task {k}"


@pytest.mark.parametrize("seed", SEEDS)
def test_kb_predicates_equal_the_fixture_atoms(domain, engine, seed):
    """The KB's L1 predicates, computed in clingo from the scaled facts, on every initial
    state (against the fixture atoms) and every transition state (against upstream's
    predicates, which the test above ties to the fixture)."""
    fx = C.load_fixture("cover", seed)
    m = domain.model
    for k, (task, atoms) in enumerate(zip(domain.tasks("test", seed), fx["init_atoms"])):
        assert B.kb_atoms(engine, m, task.init, task.goal) == atoms, f"seed {seed} task {k}"
    covered = 0
    for tr in _transitions(fx):
        for key in ("state", "next_state"):
            s = m.state_from_json(tr[key])
            assert B.kb_atoms(engine, m, s) == m.abstract(s)
            covered += any(a.startswith("Covers") for a in m.abstract(s))
    assert covered > 0  # the transition states include covered targets


@pytest.mark.parametrize("seed", SEEDS)
def test_transitions_reproduce_the_fixture(domain, seed):
    fx = C.load_fixture("cover", seed)
    m = domain.model
    n_changed = 0
    for tr in _transitions(fx):
        assert tr["action_dtype"] == "float32"
        state = m.state_from_json(tr["state"])
        nxt = m.transition(state, np.array(tr["action"], dtype=np.float32))
        expected = m.state_from_json(tr["next_state"])
        assert nxt.allclose(expected, atol=1e-9), f"{tr['source']} task {tr['task_idx']} step {tr['step']}: diff {nxt.max_abs_diff(expected)}"
        n_changed += not state.allclose(expected, atol=0.0)
    assert 0 < n_changed < len(_transitions(fx))  # both real moves and no-ops are checked


def test_pick_and_place_rules():
    m = CoverModel()
    t = m.generate_tasks(np.random.default_rng(10000), 1, "test")[0]
    s = t.init.set("block0", grasp=-1.0).set("block1", grasp=-1.0)
    b0 = float(s.get("block0", "pose"))
    picked = m.transition(s, np.array([b0 + 0.01], dtype=np.float32))
    assert np.isclose(picked.get("block0", "grasp"), np.float32(b0 + 0.01) - b0)
    assert picked.get("robby", "hand") == np.float32(b0 + 0.01)
    # a place away from every target is refused; over target0 it lands and releases
    assert m.transition(picked, np.array([0.999], dtype=np.float32)) == picked
    tp = float(s.get("target0", "pose"))
    placed = m.transition(picked, np.array([tp], dtype=np.float32))
    assert placed.get("block0", "grasp") == -1.0 and m.holds(C.GroundAtom.parse("Covers(block0:block, target0:target)"), placed)
    with pytest.raises(DomainError):
        m.check_action(np.array([1.5], dtype=np.float32))
    with pytest.raises(DomainError):
        m.action_from_calls((PrimitiveCall("move_hand", (1, 2)), PrimitiveCall("move_hand", (3,))), s)


def test_kb_solves_a_task(domain, engine):
    spec = domain.episodes("seed:0", episodes=3)[2]  # goal: both blocks on their targets
    assert len(domain.task_of(spec).goal) == 2
    rec = run_episode(engine, domain, spec, keep_log=False)
    assert rec.success and 2 <= rec.steps <= 4


def test_kb_action_is_a_kb_target(domain, engine):
    from kintsugi.engine import State

    task = domain.tasks("test", 0)[0]  # holding block1, goal Covers(block0, target0)
    d = engine.decide(State.of(domain.model.s0_facts(task.init, task.goal), ()))
    assert d.status == "action" and d.action == "park(block1,target1)"
    (call,) = d.calls
    assert call == PrimitiveCall("move_hand", (domain.model.scaled(task.init.get("target1", "pose")),))


def test_random_baseline_repeats_and_uses_the_environment(domain):
    base = domain.baselines()["random"]
    specs = domain.episodes("seed:1", episodes=6)
    runs = [[base(s) for s in specs] for _ in range(2)]
    strip = lambda r: {k: v for k, v in r.items() if k != "wall_s"}  # noqa: E731
    assert [strip(r) for r in runs[0]] == [strip(r) for r in runs[1]]
    for r, s in zip(runs[0], specs):
        assert r["episode_id"] == s.episode_id and 1 <= r["steps"] <= s.horizon
        assert r["success"] or r["steps"] == s.horizon
