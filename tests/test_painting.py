"""Predicators ``painting`` against the golden fixtures, and its KB policy.

For every fixture seed: the 50 test tasks equal the fixtures exactly; the predicates'
truth values equal the fixture atoms, both the Python predicates (the success signal) and
the KB's L1 predicates computed by clingo from the scaled integer S0 facts; the transition
function reproduces every fixture transition to 1e-9 (float32 throughout, as upstream).
Whole-bank rollouts are in benchmarks/RESULTS.md.
"""

from __future__ import annotations

import pytest

from kintsugi.domain import PrimitiveCall
from kintsugi.domains.predicators import common
from kintsugi.domains.predicators.painting import PaintingDomain, world as W
from kintsugi.engine import Engine, State as EState
from kintsugi.registry import get_domain
from kintsugi.runner import run_episode
from predicators_checks import FIXTURE_SEEDS, check_kb_atoms_along_kb_rollouts, check_tasks_and_atoms, check_transitions

ENV = "painting"
SEEDS = common.fixture_seeds(ENV)


@pytest.fixture(scope="module")
def domain() -> PaintingDomain:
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
    ops = {W.operation(common.feature_dicts(s), [float(v) for v in action]) for s, action in check_transitions(domain, engine, seed)}
    assert {"pick", "paint", "place"} <= ops


def _task_state(domain, seed=0, k=0) -> dict:
    return {o: dict(f) for o, f in common.feature_dicts(domain.task_of(domain.episodes(f"seed:{seed}")[k]).init).items()}


def test_operation_choice_and_ties(domain):
    s = _task_state(domain)
    base = [1.65, -5.0, 0.265, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert W.operation(s, [*base[:4], 1.0, 0.0, 0.0, 0.0]) == "pick"
    assert W.operation(s, [*base[:4], -1.0, 0.0, 0.0, 0.0]) == "place"
    assert W.operation(s, [*base[:5], 0.9, 0.0, 0.0]) == "wash"
    assert W.operation(s, [*base[:5], 0.0, 0.9, 0.0]) == "dry"
    # wash and dry both 0: a tie, the earlier (wash) wins
    assert W.operation(s, [*base[:5], 0.9, 0.9, 0.0]) == "wash"
    assert W.operation(s, [*base[:7], W.f32(s[W.BOX]["color"])]) == "paint"


def test_closed_lid_is_a_failed_step_not_a_crash(domain):
    spec = next(sp for sp in domain.episodes("seed:0") if domain.task_of(sp).init.get("box_lid", "is_open") == 0)
    env = domain.make_env(spec)
    env.reset()
    obj = env.task.init.names("obj")[-1]
    env.state = env.state.set(obj, grasp=1.0, held=1.0).set("robby", fingers=0.0)
    with pytest.raises(common.EnvironmentFailure, match="Box lid is closed"):
        domain.model.transition(env.state, domain.model.action_from_calls((PrimitiveCall("place", (1650000, 500000, 265000)),), env.state))
    r = env.execute((PrimitiveCall("place", (1650000, 500000, 265000)),))
    assert r.done and not r.success and "Box lid is closed." in r.feedback


def test_the_kb_opens_the_lid_first(domain, engine):
    for spec in domain.episodes("seed:1")[:10]:
        task = domain.task_of(spec)
        d = engine.decide(EState.of(domain.model.s0_facts(task.init, task.goal)), trace=False)
        if task.init.get("box_lid", "is_open") == 0:
            assert d.action == "open_lid(box_lid)"
        else:
            assert d.action != "open_lid(box_lid)"


def test_one_task_solved_by_the_kb(domain, engine):
    spec = domain.episodes("seed:0")[1]
    rec = run_episode(engine, domain, spec, keep_log=False)
    assert rec.success and rec.error is None and rec.invalid_actions == 0 and rec.steps <= 30


def test_banks(domain):
    assert len(domain.episodes("test")) == 500
    assert [len(domain.task_of(s).init.names("obj")) for s in domain.episodes("seed:0")[:4]] == [3, 4, 3, 4]
    assert [len(t.init.names("obj")) for t in domain.tasks("train", 0)[:2]] == [2, 3]


@pytest.mark.slow
def test_every_test_task_is_solved(domain):
    from kintsugi.runner import run_bank

    specs = domain.episodes("test")
    recs = run_bank("painting", specs, domain.default_kb(), workers=1, progress=False)
    assert sum(r.success for r in recs) == len(specs) == 500


def test_kb_atoms_agree_along_kb_rollouts(domain, engine):
    """Beyond the fixture states: every state the KB policy itself visits on a few tasks."""
    assert check_kb_atoms_along_kb_rollouts(domain, engine) >= 20
