"""Predicators ``painting`` against the golden fixtures, and its KB policy.

For every fixture seed: the 50 test tasks equal the fixtures exactly; the predicates'
truth values equal the fixture atoms, both the Python predicates (the success signal) and
the KB's L1 predicates computed by clingo from the scaled integer S0 facts; the transition
function reproduces every fixture transition to 1e-9 (float32 throughout, as upstream).
Whole-bank rollouts are in benchmarks/RESULTS.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from kintsugi.domain import PrimitiveCall
from kintsugi.domains.predicators import common
from kintsugi.domains.predicators.painting import PaintingDomain, world as W
from kintsugi.engine import Engine, State as EState
from kintsugi.registry import get_domain
from kintsugi.runner import run_episode

ENV = "painting"
SEEDS = common.fixture_seeds(ENV)
OBJ, BOX, SHELF, LID, ROBOT = "obj", "box", "shelf", "lid", "robot"
# KB predicate -> (upstream name, argument types)
KB_ATOMS = {
    ("in_box", 2): ("InBox", (OBJ, BOX)),
    ("in_shelf", 2): ("InShelf", (OBJ, SHELF)),
    ("is_box_color", 2): ("IsBoxColor", (OBJ, BOX)),
    ("is_shelf_color", 2): ("IsShelfColor", (OBJ, SHELF)),
    ("gripper_open", 1): ("GripperOpen", (ROBOT,)),
    ("on_table", 1): ("OnTable", (OBJ,)),
    ("not_on_table", 1): ("NotOnTable", (OBJ,)),
    ("holding_top", 1): ("HoldingTop", (OBJ,)),
    ("holding_side", 1): ("HoldingSide", (OBJ,)),
    ("holding", 1): ("Holding", (OBJ,)),
    ("is_wet", 1): ("IsWet", (OBJ,)),
    ("is_dry", 1): ("IsDry", (OBJ,)),
    ("is_dirty", 1): ("IsDirty", (OBJ,)),
    ("is_clean", 1): ("IsClean", (OBJ,)),
    ("is_open", 1): ("IsOpen", (LID,)),
}


@pytest.fixture(scope="module")
def domain() -> PaintingDomain:
    return get_domain(ENV)


@pytest.fixture(scope="module")
def engine(domain) -> Engine:
    return Engine.from_file(domain.default_kb())


def kb_atoms(engine: Engine, model: common.EnvModel, state: common.State, goal=()) -> list[str]:
    m = engine.solve(EState.of(model.s0_facts(state, goal)))
    out = []
    for (name, arity), (up, types) in KB_ATOMS.items():
        for a in m.ctl.symbolic_atoms.by_signature(name, arity):
            if a.is_fact:
                args = ", ".join(f"{s.name}:{t}" for s, t in zip(a.symbol.arguments, types))
                out.append(f"{up}({args})")
    return sorted(out)


def _dict(state: common.State) -> dict:
    return {o.name: dict(zip(o.type.features, o.values)) for o in state.objects}


def test_fixtures_are_there():
    assert SEEDS == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("seed", SEEDS)
def test_tasks_and_atoms_equal_the_fixture(domain, engine, seed):
    fx = common.load_fixture(ENV, seed)
    specs = domain.episodes(f"seed:{seed}")
    assert len(specs) == len(fx["tasks"]) == 50
    for k, spec in enumerate(specs):
        d = domain.describe(spec)
        assert d["objects"] == fx["tasks"][k]["objects"], (seed, k)
        assert d["goal"] == fx["tasks"][k]["goal"], (seed, k)
        assert d["init_atoms"] == fx["init_atoms"][k], (seed, k)
        assert W.atoms(_dict(domain.model.state_from_json(fx["tasks"][k]))) == fx["init_atoms"][k]
        task = domain.task_of(spec)
        assert kb_atoms(engine, domain.model, task.init, task.goal) == fx["init_atoms"][k], (seed, k)


@pytest.mark.parametrize("seed", SEEDS)
def test_transitions_reproduce_the_fixture(domain, engine, seed):
    fx = common.load_fixture(ENV, seed)
    model = domain.model
    trans = fx["transitions"] + fx["extra_transitions"]
    assert len(trans) == 50
    ops = set()
    for t in trans:
        s = model.state_from_json(t["state"])
        action = np.array(t["action"], dtype=np.float32)
        assert t.get("exception") is None
        nxt = model.transition(s, action)
        want = model.state_from_json(t["next_state"])
        assert nxt.allclose(want, atol=1e-9), (seed, t["source"], t["step"], nxt.max_abs_diff(want))
        if not want.allclose(s, atol=0.0):
            ops.add(W.operation(_dict(s), [float(v) for v in action]))
        for st in (s, want):
            assert kb_atoms(engine, model, st) == model.abstract(st)
    assert {"pick", "paint", "place"} <= ops


def _task_state(domain, seed=0, k=0) -> dict:
    return _dict(domain.task_of(domain.episodes(f"seed:{seed}")[k]).init)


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
    model, seen = domain.model, 0
    for spec in domain.episodes("seed:2")[:4]:
        env = domain.make_env(spec)
        obs, prev = env.reset(), ()
        for _ in range(40):
            assert kb_atoms(engine, model, env.state) == model.abstract(env.state)
            seen += 1
            d = engine.decide(EState.of(obs.facts, prev), trace=False)
            r = env.execute(d.calls)
            obs, prev = r.observation, d.fields
            if r.done:
                assert r.success
                assert kb_atoms(engine, model, env.state) == model.abstract(env.state)
                break
    assert seen >= 20
