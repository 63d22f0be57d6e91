"""pybullet_cover: cover's tasks with the Panda's joints, validated against the fixture;
the PyBullet scene's observation and hand-region rule; one task solved by the KB."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from kintsugi.domain import PrimitiveCall
from kintsugi.domains.predicators import common as C
from kintsugi.domains.predicators import base as B
from kintsugi.errors import EXIT_DOMAIN_ERROR, DomainError

pytest.importorskip("pybullet")

from kintsugi.domains.predicators.cover import CoverDomain  # noqa: E402
from kintsugi.domains.predicators.pybullet_cover import PyBulletCoverDomain, sim  # noqa: E402
from kintsugi.engine import Engine  # noqa: E402
from kintsugi.registry import get_domain  # noqa: E402
from kintsugi.runner import run_episode  # noqa: E402

SEEDS = C.fixture_seeds("pybullet_cover")
needs_fixture = pytest.mark.skipif(not SEEDS, reason="pybullet_cover fixture not available")


@pytest.fixture(scope="module")
def domain() -> PyBulletCoverDomain:
    return PyBulletCoverDomain()


@pytest.fixture(scope="module")
def engine(domain) -> Engine:
    return Engine.from_file(domain.default_kb())


def _tool(q):
    (x, y, z), _ = sim.world().kin.tool_pose(q)
    return x, sim.to_pose(y), z


def test_registry_banks_and_action_space(domain):
    d = get_domain("pybullet_cover")
    assert isinstance(d, PyBulletCoverDomain) and d.horizon == 1000
    assert len(d.episodes("test")) == 500 and len(d.episodes("seed:1")) == 50
    if SEEDS:
        meta = C.load_fixture("pybullet_cover", SEEDS[0])["meta"]
        assert list(domain.model.action_space.low) == meta["action_space"]["low"]
        assert list(domain.model.action_space.high) == meta["action_space"]["high"]
        assert meta["cfg"]["horizon"] == d.horizon


@needs_fixture
@pytest.mark.parametrize("seed", SEEDS)
def test_abstract_tasks_equal_the_fixture(domain, engine, seed):
    """Objects, features and goals exactly; the initial atoms by upstream's predicates and by
    the KB; the initial joints put the tool where upstream's reset puts it, and so do
    upstream's own joints through this Panda model (same kinematic chain and tool point)."""
    fx = C.load_fixture("pybullet_cover", seed)
    cover = CoverDomain().tasks("test", seed)
    tasks = domain.tasks("test", seed)
    for k, (task, ft, atoms) in enumerate(zip(tasks, fx["tasks"], fx["init_atoms"])):
        assert task.init.to_json()["objects"] == ft["objects"] == cover[k].init.to_json()["objects"], f"task {k}"
        assert [str(a) for a in task.goal] == ft["goal"]
        assert domain.model.abstract(task.init) == atoms
        assert B.kb_atoms(engine, domain.model, task.init, task.goal) == atoms
        hand = float(task.init.get("robby", "hand"))
        want = (1.35, hand, 0.65)
        for q in (task.init.extra_value("simulator_state"), ft["simulator_state"]):
            got = _tool(q)
            assert math.dist(got[::2], want[::2]) < 1e-4 and abs(got[1] - hand) < 1e-4, f"task {k}: {got} vs {want}"
        assert task.init.extra_value("simulator_state")[7:] == ft["simulator_state"][7:] or abs(task.init.extra_value("simulator_state")[7] - ft["simulator_state"][7]) < 1e-6


@needs_fixture
def test_fixture_observations_agree_with_the_model(domain, engine):
    """Every fixture state (float32 observations from upstream's PyBullet): the KB's predicates
    equal upstream's, and the robot features are the tool point of its joints here (within
    1.5e-3 = 1 mm: upstream reads the link state of the last simulation substep, a little
    behind the joints while the arm moves)."""
    fx = C.load_fixture("pybullet_cover", SEEDS[0])
    held_seen = set()
    for tr in fx["transitions"]:
        for key in ("state", "next_state"):
            s = domain.model.state_from_json(tr[key])
            atoms = domain.model.abstract(s)
            assert B.kb_atoms(engine, domain.model, s) == atoms
            held_seen |= {a for a in atoms if a.startswith("Holding")}
            x, hand, z = _tool(s.extra_value("simulator_state"))
            assert abs(x - float(s.get("robby", "pose_x"))) < 1e-3 and abs(z - float(s.get("robby", "pose_z"))) < 1e-3
            assert abs(hand - float(s.get("robby", "hand"))) < 1.5e-3
    assert held_seen == {"Holding(block0:block)", "Holding(block1:block)"}


@needs_fixture
def test_fixture_transitions_replay_in_this_scene(domain):
    """Each fixture transition (upstream's executed oracle steps of task 0: moves, the grasp
    of block0 at step 42, the releases at steps 16 and 67), replayed from the fixture's own
    pre-state and joints: the same next-state atoms, and features within 1e-3 (0.7 mm) of
    upstream's physics. Not 1e-9: another robot model, IK and solver state (README)."""
    from kintsugi.domains.predicators.cover.env import hand_regions

    fx = C.load_fixture("pybullet_cover", SEEDS[0])
    w = sim.world()
    worst = 0.0
    for tr in fx["transitions"]:
        s = domain.model.state_from_json(tr["state"])
        expected = domain.model.state_from_json(tr["next_state"])
        w.reset(s, use_joints=True)
        w.obs = s  # the finger reference of the step is the observed pre-state, as upstream
        got = w.step(np.array(tr["action"], dtype=np.float32), hand_regions(s))
        assert domain.model.abstract(got) == domain.model.abstract(expected), f"step {tr['step']}"
        diff = max(abs(a - b) for oa, ob in zip(got.objects, expected.objects) for a, b in zip(oa.values, ob.values))
        assert diff < 1e-3, f"step {tr['step']}: {diff}"
        worst = max(worst, diff)
    assert worst > 0.0  # a different simulator state, not a copy


def test_hand_region_rule_and_observation(domain):
    spec = domain.episodes("seed:0", episodes=3)[2]  # hand empty at 0.5
    env = domain.make_env(spec)
    env.reset()
    s0 = env.state
    assert all(o.dtype == "float32" for o in s0.objects) and s0.names() == ("block0", "block1", "robby", "target0", "target1")
    assert abs(float(s0.get("robby", "hand")) - 0.5) < 1e-4
    regions = [(lb, ub) for lb, ub in sim_regions(s0)]
    outside = next(y for y in np.linspace(0.02, 0.98, 97) if not any(lb <= y <= ub for lb, ub in regions))
    y = int(outside * 10**6)
    # moving at travel height is free
    for _ in range(25):
        r = env.execute((PrimitiveCall("move_tool", (y, 650000, 40000)),))
        assert r.feedback == ""
    assert abs(float(env.state.get("robby", "hand")) - outside) < 1e-3
    # going down over no hand region: allowed while the commanded tool height stays above
    # (0.2325 + 0.65) / 2, then a no-op (nothing moves)
    feedback = []
    for _ in range(15):
        before = env.state
        r = env.execute((PrimitiveCall("move_tool", (y, 232500, 40000)),))
        feedback.append(r.feedback)
        if r.feedback == "no-op":
            assert env.state == before
    assert feedback[0] == "" and feedback[-1] == "no-op"
    assert float(env.state.get("robby", "pose_z")) > sim.Z_THRESH - 1e-3
    with pytest.raises(DomainError):
        env.execute((PrimitiveCall("move_tool", (1, 2)),))
    env.close()


def sim_regions(state):
    from kintsugi.domains.predicators.cover.env import hand_regions

    return hand_regions(state)


def test_kb_solves_a_task(domain, engine):
    spec = domain.episodes("seed:0", episodes=1)[0]  # holding block1; goal Covers(block0, target0)
    rec = run_episode(engine, domain, spec, keep_log=False)
    assert rec.success, rec
    assert rec.steps < 200


def test_missing_pybullet_is_a_domain_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pybullet", None)
    with pytest.raises(DomainError) as e:
        sim.pybullet_modules()
    assert e.value.exit_code == EXIT_DOMAIN_ERROR and "pip install" in str(e.value)


def test_an_episode_does_not_depend_on_earlier_ones(domain, engine):
    from kintsugi.engine import State

    specs = domain.episodes("seed:0", episodes=3)

    def rollout(spec, n=25):
        env = domain.make_env(spec)
        obs, prev, states = env.reset(), (), [env.state]
        for _ in range(n):
            d = engine.decide(State.of(obs.facts, prev), trace=False)
            r = env.execute(d.calls)
            prev, obs = d.fields, r.observation
            states.append(env.state)
        return states

    first = rollout(specs[2])
    rollout(specs[0])
    assert rollout(specs[2]) == first
