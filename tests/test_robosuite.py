"""Fast tests of the RoboSuite adapter (kintsugi.domains.robosuite) and its KB.

The simulator tests need robosuite (MuJoCo); they are skipped without it. They share
one module-scoped environment per task (robosuite's numba kernels compile on first use,
10-25 s, paid once per test process). No rendering anywhere. Whole banks are a
benchmark (benchmarks/robosuite), not a test.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from kintsugi.cli import main
from kintsugi.domain import EpisodeSpec, PrimitiveCall
from kintsugi.domains.robosuite import SINGLE_ARM, TASKS, observation as O, skills as S, tasks as T
from kintsugi.domains.robosuite import domain as D
from kintsugi.domains.robosuite.domain import RoboSuiteDomain
from kintsugi.engine import Engine, State
from kintsugi.errors import EXIT_DOMAIN_ERROR, DomainError
from kintsugi.registry import get_domain

ROOT = Path(__file__).resolve().parents[1]
HAVE_ROBOSUITE = importlib.util.find_spec("robosuite") is not None
needs_sim = pytest.mark.skipif(not HAVE_ROBOSUITE, reason="robosuite is not installed")


@pytest.fixture(scope="module")
def domain() -> RoboSuiteDomain:
    return RoboSuiteDomain()


@pytest.fixture(scope="module")
def engine() -> Engine:
    return Engine.from_file(ROOT / "kb" / "robosuite" / "robosuite.kb")


def _quat_z(deg: float) -> list[float]:
    """robosuite (x, y, z, w) quaternion of a rotation about z."""
    h = math.radians(deg) / 2.0
    return [0.0, 0.0, math.sin(h), math.cos(h)]


def _hand_down(yaw: float = 0.0) -> list[float]:
    """(x, y, z, w) of the hand pointing down with the given yaw: Rz(yaw) * Rx(180)."""
    h = math.radians(yaw) / 2.0
    return [math.cos(h), math.sin(h), 0.0, 0.0]


def _obs(hand=(-0.1, 0.0, 1.0), cube=(0.02, 0.01, 0.82), cube_yaw=30.0, gap=0.08):
    return {
        "robot0_eef_pos": np.array(hand),
        "robot0_eef_quat": np.array(_hand_down(0.0)),
        "robot0_gripper_qpos": np.array([gap / 2, -gap / 2]),
        "robot0_joint_pos": np.array([0, 0, 0, 0, 0, 0, math.radians(S.WRIST_ZERO)]),
        "cube_pos": np.array(cube),
        "cube_quat": np.array(_quat_z(cube_yaw)),
        "gripper_to_cube_pos": np.array(cube) - np.array(hand),
        "object-state": np.zeros(10),
    }


# --------------------------------------------------------------------------- registry, banks, errors


def test_registry_finds_the_domain():
    d = get_domain("robosuite")
    assert d.name == "robosuite"
    assert "single_arm" in d.banks()
    assert d.default_kb() and d.default_kb().endswith("kb/robosuite/robosuite.kb")


def test_bank_sizes_ids_and_task_spellings(domain):
    specs = domain.episodes("single_arm", episodes=2)
    assert len(specs) == 30 and len(SINGLE_ARM) == 15
    assert specs[0].episode_id == "lift/train/0" and specs[0].horizon == 500 and specs[0].family == "lift"
    assert len(domain.episodes("single_arm")) == 15 * T.DEFAULT_EPISODES
    for name in ("PickPlaceCan", "pick_place_can", "pick-place-can"):
        (spec,) = domain.episodes(name, episodes=1)
        assert spec.family == "pick_place_can"
    (one,) = domain.episodes("Lift@17")
    assert one.seed == 17 and one.family == "lift"


def test_train_and_heldout_seeds_are_disjoint(domain):
    n = 300
    train = {(s.family, s.seed) for s in domain.episodes("single_arm", split="train", episodes=n)}
    held = {(s.family, s.seed) for s in domain.episodes("single_arm", split="heldout", episodes=n)}
    assert not train & held
    assert {s for _, s in train} == set(range(n))
    assert {s for _, s in held} == set(range(T.HELDOUT_BASE, T.HELDOUT_BASE + n))


@pytest.mark.parametrize("bank, opts", [("NoSuchTask", {}), ("Lift@x", {}), ("Lift@-3", {}), ("Lift@99999999999", {}), ("lift", {"split": "test"}), ("lift", {"episodes": 0})])
def test_bad_banks_seeds_and_options_are_domain_errors(domain, bank, opts):
    with pytest.raises(DomainError):
        domain.episodes(bank, **opts)


def test_bad_seed_in_a_spec_is_a_domain_error():
    from kintsugi.domains.robosuite.env import RoboSuiteEnv

    for seed in (None, -1, "3", 2**40):
        with pytest.raises(DomainError):
            RoboSuiteEnv(EpisodeSpec("robosuite", "lift", "x", 500, "lift", seed, {"task": "lift"}))
    with pytest.raises(DomainError):
        RoboSuiteEnv(EpisodeSpec("robosuite", "x", "x", 500, "nope", 0, {"task": "nope"}))


def test_cli_exit_5_for_bad_task_and_bad_seed(capsys):
    assert main(["run", "--domain", "robosuite", "--bank", "NoSuchTask", "--workers", "1", "--no-progress"]) == EXIT_DOMAIN_ERROR
    assert "unknown robosuite bank" in capsys.readouterr().err
    assert main(["run", "--domain", "robosuite", "--bank", "Lift@seven", "--workers", "1", "--no-progress"]) == EXIT_DOMAIN_ERROR
    assert "bad seed" in capsys.readouterr().err


def test_missing_robosuite_is_exit_5(monkeypatch, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(D.importlib.util, "find_spec", lambda name, *a: None if name == "robosuite" else real(name, *a))
    with pytest.raises(DomainError, match="robosuite is not installed"):
        RoboSuiteDomain().episodes("lift", episodes=1)
    assert main(["run", "--domain", "robosuite", "--bank", "lift", "--episodes", "1", "--workers", "1", "--no-progress"]) == EXIT_DOMAIN_ERROR
    assert "pip install" in capsys.readouterr().err


# --------------------------------------------------------------------------- S0 facts and skills


def test_raw_facts_are_named_integers_of_the_contract(engine):
    facts = O.raw_facts(_obs(), "lift")
    assert facts[0] == ("task_name", "lift")
    assert all(isinstance(v, (int, str)) and not isinstance(v, bool) for f in facts for v in f[1:])
    table = {(f[0], f[1]) if f[0] in ("pos", "rel") else f[0]: f for f in facts if f[0] in ("pos", "rel", "opening")}
    assert ("pos", "hand") in {(f[0], f[1]) for f in facts}
    assert ("pos", "cube", "x", 20) in facts and ("pos", "cube", "z", 820) in facts
    assert ("rel", "cube", "z", -180) in facts and ("opening", 80) in facts
    assert ("yaw", "cube", 30) in facts and ("yaw", "hand", 0) in facts and ("tilt", "hand", 0) in facts
    assert ("heading", "cube", 870, 500) in facts
    assert table
    engine.validate(State.of(facts, ()))  # every fact is a declared S0 raw fact of the right shape


def test_s0_contract_declares_every_emitted_predicate():
    text = (ROOT / "domains" / "robosuite" / "contract.kb").read_text()
    arity = {"task_name": 1, "pos": 3, "yaw": 2, "tilt": 2, "heading": 3, "axis": 5, "rel": 3, "opening": 1, "hinge": 1, "latch": 1, "wiped": 1, "contact": 1, "radius": 2, "flag": 2}
    for name, n in arity.items():
        line = next(l for l in text.splitlines() if l.startswith(f"raw {name}("))
        assert line.split("(", 1)[1].split(")")[0].count(",") == n - 1, name
    for prim, n in S.PRIMITIVES.items():
        assert f"primitive {prim}" in text


def test_axis_facts_are_the_columns_of_the_rotation_x1000():
    facts = O.raw_facts(_obs(cube_yaw=30.0), "lift")
    assert ("axis", "cube", "x", 866, 500, 0) in facts and ("axis", "cube", "y", -500, 866, 0) in facts
    assert ("axis", "cube", "z", 0, 0, 1000) in facts
    # the hand points down (its z axis along -z), its x axis along world x
    assert ("axis", "hand", "z", 0, 0, -1000) in facts and ("axis", "hand", "x", 1000, 0, 0) in facts
    assert facts == O.raw_facts(_obs(cube_yaw=30.0), "lift")  # deterministic


def test_orient_to_and_level_turn_the_hand_toward_their_targets():
    obs = _obs(hand=(0.0, 0.0, 1.0))  # hand pointing down, x along world x
    ctl = S.Controller()
    ctl.reset()
    # approach to +x, hand x axis up: a quarter turn about world -y (z goes from -z to +x)
    a = ctl.action((PrimitiveCall("orient_to", (1000, 0, 0, 0, 0, 1000)),), obs)
    assert a.shape == (7,) and a[4] < 0 and abs(a[3]) < 1e-9 and abs(a[5]) < 1e-9
    b = ctl.action((PrimitiveCall("hold", ()),), obs)
    assert np.allclose(a, b)  # the orientation target is latched
    ctl.action((PrimitiveCall("rotate_to_yaw", (0, 360)),), obs)
    assert not ctl.action((PrimitiveCall("hold", ()),), obs)[3:6].any()  # back to pointing down, at the yaw reached
    # level: a held part's axis 10 degrees off the vertical toward +x is turned back upright (about -y)
    v = (int(1000 * math.sin(math.radians(10))), 0, int(1000 * math.cos(math.radians(10))))
    c = ctl.action((PrimitiveCall("level", v + (0, 0, 1000)),), obs)
    assert c[4] < 0 and abs(c[3]) < 1e-9
    assert np.allclose(S.min_rotation((1, 0, 0), (0, 1, 0)), (0, 0, math.pi / 2))
    R = S.hand_frame((0, 1000, 0), (0, 0, -1000))
    assert np.allclose(R, [[0, -1, 0], [0, 0, 1], [-1, 0, 0]])
    with pytest.raises(DomainError):
        S.hand_frame((0, 0, 1000), (0, 0, 500))


def test_kb_first_decision_on_tool_hang_is_over_the_frames_grip(engine):
    # the frame on its side: its own y axis down, its rod (own z axis) along world +y
    h = math.sqrt(0.5)
    obs = _obs()
    for k in ("cube_pos", "cube_quat", "gripper_to_cube_pos"):
        del obs[k]
    obs.update({
        "frame_pos": np.array([-0.1, -0.3, 0.84]), "frame_quat": np.array([-h, 0.0, 0.0, h]),
        "base_pos": np.array([-0.08, 0.0, 0.806]), "base_quat": np.array([0.0, 0.0, 0.0, 1.0]),
        "tool_pos": np.array([0.02, -0.19, 0.84]), "tool_quat": np.array(_quat_z(-116.0)),
        "frame_is_assembled": np.array([0.0]), "tool_on_frame": np.array([0.0]),
    })
    facts = O.raw_facts(obs, "tool_hang")
    assert ("axis", "frame", "z", 0, 1000, 0) in facts and ("axis", "frame", "y", 0, 0, -1000) in facts
    d = engine.decide(State.of(facts, ()))
    assert d.status == "action" and d.action == "th_hover"
    calls = {c.name: c.args for c in d.calls}
    # the grip is 34 mm from the corner along -z of the frame; the hand 60 mm over it, its x axis toward the tip
    assert calls["move_to"][:3] == (-100, -300 - 34, 840 + 60)
    assert calls["orient_to"] == (0, 0, -1000, 0, -1000, 0)


def test_entities_are_snake_case_objects_of_the_dict():
    obs = {"robot0_eef_pos": 0, "cubeA_pos": 0, "cubeA_quat": 0, "SquareNut_pos": 0, "SquareNut_to_robot0_eef_pos": 0, "wipe_centroid": 0, "door_pos": 0}
    assert O.entities(obs) == {"cube_a": ("cubeA_pos", "cubeA_quat"), "door": ("door_pos", None), "square_nut": ("SquareNut_pos", None), "wipe_centroid": ("wipe_centroid", None)}


def test_quantization_makes_nearby_states_repeat():
    a = O.raw_facts(_obs(hand=(-0.1001, 0.0002, 1.0004)), "lift")
    b = O.raw_facts(_obs(hand=(-0.0998, -0.0003, 0.9996)), "lift")
    assert [f for f in a if f[:2] == ("pos", "hand")] == [f for f in b if f[:2] == ("pos", "hand")]


def test_nearest_yaw_respects_symmetry_and_the_wrist_range():
    assert S.nearest_yaw(0.0, 100.0, 90) == 10.0
    assert S.nearest_yaw(0.0, -170.0, 180) == 10.0
    assert S.nearest_yaw(170.0, -170.0, 360) == 190.0
    # 260 is beyond the wrist's reach (48 + 157): the turn goes the long way round instead
    assert S.nearest_yaw(200.0, -100.0, 360) == -100.0


def test_controller_composes_move_turn_and_grip():
    ctl = S.Controller()
    ctl.reset()
    obs = _obs(hand=(0.0, 0.0, 1.0))
    a = ctl.action((PrimitiveCall("move_to", (50, 0, 1000, 10)), PrimitiveCall("rotate_to_yaw", (20, 360)), PrimitiveCall("grip", (100,))), obs)
    assert a.shape == (7,)
    assert a[0] == pytest.approx(0.5) and a[1] == pytest.approx(0.0) and a[6] == 1.0
    assert a[5] > 0  # turning toward +20 degrees about z
    b = ctl.action((PrimitiveCall("hold", ()),), obs)
    assert b[6] == 1.0 and not b[:3].any()  # the effort is latched
    with pytest.raises(DomainError):
        ctl.action((PrimitiveCall("fly", ()),), obs)
    with pytest.raises(DomainError):
        ctl.action((PrimitiveCall("move_to", (1, 2)),), obs)
    assert S.Controller(has_gripper=False).action((PrimitiveCall("hold", ()),), obs).shape == (6,)


def test_kb_first_decision_on_lift_is_a_hover_over_the_cube(engine):
    d = engine.decide(State.of(O.raw_facts(_obs(), "lift"), ()))
    assert d.status == "action" and d.action == "hover(cube)"
    move = next(c for c in d.calls if c.name == "move_to")
    assert move.args[:3] == (20, 10, 820 + 80)
    turn = next(c for c in d.calls if c.name == "rotate_to_yaw")
    assert turn.args == (30, 90)


def test_every_task_of_the_bank_has_a_family(engine):
    text = (ROOT / "kb" / "robosuite" / "tasks.kb").read_text()
    for task in TASKS:
        assert f"family_of({task}, " in text, task


# --------------------------------------------------------------------------- the simulator


@pytest.fixture(scope="module")
def lift_env():
    if not HAVE_ROBOSUITE:
        pytest.skip("robosuite is not installed")
    from kintsugi.domains.robosuite.env import raw_env

    return raw_env("lift")


@needs_sim
def test_seeded_reset_is_deterministic(lift_env):
    from kintsugi.domains.robosuite.env import seeded_reset

    def roll(seed):
        _env, obs = seeded_reset("lift", seed)
        facts = [O.raw_facts(obs, "lift")]
        ctl = S.Controller()
        ctl.reset()
        for _ in range(3):
            obs, *_ = _env.step(ctl.action((PrimitiveCall("move_to", (0, 0, 900, 10)),), obs))
            facts.append(O.raw_facts(obs, "lift"))
        return facts

    a = roll(3)
    b = roll(4)
    c = roll(3)
    assert a == c
    assert a[0] != b[0]  # another seed places the cube elsewhere


def test_sorted_choice_draws_the_same_name_whatever_the_order_of_the_names():
    from kintsugi.domains.robosuite.env import SortedChoice

    names = ["Milk", "Bread", "Cereal", "Can"]
    picks = set()
    for order in (names, names[::-1], sorted(names), names[2:] + names[:2]):
        rng = np.random.default_rng(11)
        proxy = SortedChoice(rng)
        picks.add(proxy.choice(list(order)))
        assert proxy.integers(0, 1000) == np.random.default_rng(11).integers(0, 1000, size=2)[1]  # shared state
    assert len(picks) == 1
    assert SortedChoice(np.random.default_rng(1)).choice([3, 1, 2]) == np.random.default_rng(1).choice([3, 1, 2])


@needs_sim
def test_single_object_tasks_pick_the_same_object_whatever_the_hash_seed():
    # robosuite chooses the object of PickPlaceSingle / NutAssemblySingle from a set of
    # names, whose order follows PYTHONHASHSEED; the adapter's reset must not
    import os
    import subprocess
    import sys

    code = (
        "from kintsugi.domains.robosuite.env import seeded_reset\n"
        "print(*[seeded_reset(t, s)[0].obj_to_use for t in ('pick_place_single', 'nut_assembly_single') for s in (0, 1, 2, 3)])"
    )
    seen = set()
    for hash_seed in ("0", "1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed, MUJOCO_GL="egl")
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        seen.add(out.stdout.strip().splitlines()[-1])
    assert len(seen) == 1, seen
    (line,) = seen
    assert len(set(line.split()[:4])) > 1  # the seed does choose the object


@needs_sim
def test_success_signal_is_the_environments_own(lift_env, domain):
    (spec,) = domain.episodes("Lift@5")
    env = domain.make_env(spec)
    env.reset()
    r = env.execute((PrimitiveCall("hold", ()),))
    assert r.success is False and r.success == bool(env.env._check_success())
    env.close()


@needs_sim
def test_lift_one_seed_is_solved_by_the_kb(lift_env, domain, engine):
    from kintsugi.runner import run_episode

    (spec,) = domain.episodes("lift", split="heldout", episodes=1)
    rec = run_episode(engine, domain, spec, keep_log=False)
    assert rec.error is None
    assert rec.success and rec.steps < 150


def _pick_obs(**objects):
    """A PickPlace observation: the hand high over the bins, objects name -> ((x, y, z) m, yaw deg)."""
    obs = {k: v for k, v in _obs().items() if not k.startswith(("cube", "gripper_to"))}
    for name, (pos, yaw) in objects.items():
        obs[f"{name}_pos"] = np.array(pos)
        obs[f"{name}_quat"] = np.array(_quat_z(yaw))
    return obs


def _turn(engine, task, **objects):
    d = engine.decide(State.of(O.raw_facts(_pick_obs(**objects), task), ()))
    assert d.status == "action" and d.action.startswith("hover(")
    return next(c for c in d.calls if c.name == "rotate_to_yaw").args


def test_pick_grasp_yaw_takes_the_turn_window_and_a_free_finger_line(engine):
    # in the open middle of the bin: the carton's own yaw modulo its 90-degree symmetry, in [-80, 10)
    assert _turn(engine, "pick_place_milk", Milk=((0.10, -0.25, 0.885), 30.0)) == (-60, 360)
    # the cereal box (symmetry 180) at yaw -92: the yaw the wrist still holds over the goal bin, 88
    assert _turn(engine, "pick_place_cereal", Cereal=((0.10, -0.25, 0.90), -92.0)) == (88, 360)
    # 60 mm from the bin's near wall (x -90): the fingers open along world y (hand yaw 0)
    assert _turn(engine, "pick_place_milk", Milk=((-0.03, -0.25, 0.885), 30.0)) == (0, 360)
    # the cereal placed, the can next: alone it keeps the hand's yaw (0); with the milk 50 mm
    # along y the fingers open along world x instead (hand yaw 90), clear of the carton
    placed = {"Cereal": ((0.0, 0.40, 0.857), 0.0), "Bread": ((0.20, -0.40, 0.845), 0.0)}
    assert _turn(engine, "pick_place", Can=((0.15, -0.15, 0.86), 0.0), Milk=((0.0, -0.40, 0.885), 0.0), **placed) == (0, 360)
    assert _turn(engine, "pick_place", Can=((0.15, -0.15, 0.86), 0.0), Milk=((0.15, -0.10, 0.885), 0.0), **placed) == (90, 360)


def _mat_quat(m: np.ndarray) -> list[float]:
    """robosuite (x, y, z, w) quaternion of a rotation matrix (m's trace > -1 here)."""
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2.0
    return [(m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w), (m[1, 0] - m[0, 1]) / (4 * w), w]


def _swing_state(phi_deg: float, hole_shift_mm: float):
    """ToolHang mid-swing: the frame upright in the mount (its hook along world -x, so the hook's
    across-vector w is -y), the tool's handle along w, the hand turned phi_deg about w, the tool's
    hole at the swing table's row 3 point (s -5.0 mm from the arm's end, h 6 mm up) plus a shift
    along the hook; the previous step at row 3 with every earlier stage done."""
    corner = np.array([-80.0, 45.0, 1030.0])
    hook_end = corner + np.array([-91.0, 0.0, 0.0])
    hole = hook_end + np.array([5.0 + hole_shift_mm, 0.0, 6.0])  # s = -5 mm along u = -x
    tool = hole - np.array([0.0, 94.0, 0.0])  # the hole is 94 mm along the tool's -x = +y
    p = math.radians(phi_deg)
    down = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # x = w, z down
    ry = np.array([[math.cos(-p), 0.0, math.sin(-p)], [0.0, 1.0, 0.0], [-math.sin(-p), 0.0, math.cos(-p)]])
    obs = _obs(hand=tuple(tool / 1000.0))
    for k in ("cube_pos", "cube_quat", "gripper_to_cube_pos"):
        del obs[k]
    obs.update({
        "robot0_eef_quat": np.array(_mat_quat(ry @ down)),
        "frame_pos": corner / 1000.0, "frame_quat": np.array([0.0, 0.0, 0.0, 1.0]),
        "base_pos": np.array([-0.08, 0.0, 0.806]), "base_quat": np.array([0.0, 0.0, 0.0, 1.0]),
        "tool_pos": tool / 1000.0, "tool_quat": np.array(_quat_z(-90.0)),
        "frame_is_assembled": np.array([1.0]), "tool_on_frame": np.array([0.0]),
    })
    frame_done = ("over", "down", "grasped", "up", "turned", "aimed", "inserted", "released", "away", "backed")
    tool_done = ("over", "down", "grasped", "up", "carried", "tabbed")
    prev = [("th_did", "th_" + s) for s in frame_done] + [("tl_did", "tl_" + s) for s in tool_done] + [("tl_phi", 3), ("did", "tl_swing")]
    return State.of(O.raw_facts(obs, "tool_hang"), prev)


def test_kb_tool_hang_swing_advances_a_row_only_on_the_path(engine):
    # on row 3's point (15 degrees), the hand at 15 degrees: the next row (20 degrees)
    d = engine.decide(_swing_state(15.0, 0.0), trace=True)  # with its proof
    assert d.status == "action" and d.action == "tl_swing" and d.trace is not None
    assert ("tl_phi", 4) in d.fields
    calls = {c.name: c.args for c in d.calls}
    assert calls["orient_to"] == (342, 0, -940, 0, -1000, 0)  # -(sin 20 * u + cos 20 * z), x along w
    # 6 mm off along the hook: the swing stays on row 3 and pulls the hole back to its point
    d = engine.decide(_swing_state(15.0, 6.0), trace=True)
    assert d.action == "tl_swing" and ("tl_phi", 3) in d.fields
    calls = {c.name: c.args for c in d.calls}
    assert calls["orient_to"] == (259, 0, -966, 0, -1000, 0)
    # the hole is 6 mm past row 3's point toward the corner (+x): the hand is sent 6 mm back along -x
    hand_x = round(-80 - 91 + 5 + 6)
    assert calls["move_to"][0] == hand_x - 6
