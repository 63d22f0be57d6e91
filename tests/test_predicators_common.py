"""The machinery the Predicators families share: fixtures, typed dtype-faithful states,
atoms, banks, environments over a pure transition, S0 facts, descriptions, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kintsugi.domain import EpisodeSpec, PrimitiveCall
from kintsugi.domains.predicators import common as C
from kintsugi.domains.predicators import base as B
from kintsugi.errors import EXIT_DOMAIN_ERROR, DomainError

BOX = C.ObjectType("box", ("x", "wet"))
BOT = C.ObjectType("bot", ("fingers",))


def _state(x=0.3, wet=0.7):
    return C.State((C.ObjectState("box1", BOX, "float32", (x, wet)), C.ObjectState("box0", BOX, "float64", (x, wet)), C.ObjectState("rob", BOT, "float32", (1.0,))))


def _wet(state, args):
    return bool(state.get(args[0], "wet") > 0.5)


def _open(state, args):
    return bool(state.get("rob", "fingers") >= 0.8)


class ToyModel(C.EnvModel):
    """A toy model: ``dry(I)`` sets box I's wetness to 0; ``smash(_)`` raises EnvironmentFailure."""

    name = "toy"
    types = (BOT, BOX)
    predicates = (C.Predicate("GripperOpen", (), _open), C.Predicate("IsWet", ("box",), _wet))
    goal_predicates = ("IsWet",)
    action_space = C.ActionSpace((0.0,), (1.0,))
    primitives = {"dry": 1, "smash": 1}

    def generate_tasks(self, rng, num, split):
        return [C.Task(_state(x=float(rng.uniform())), (C.GroundAtom("IsWet", (("box0", "box"),)),)) for _ in range(num)]

    def transition(self, state, action):
        if action[0] > 0.9:
            raise C.EnvironmentFailure("smashed")
        name = "box0" if action[0] < 0.5 else "box1"
        return state.set(name, wet=0.0)

    def action_from_calls(self, calls, state):
        (c,) = calls
        return np.array([0.95 if c.name == "smash" else (0.25 if c.args[0] == 0 else 0.75)], dtype=np.float32)


class ToyDomain(B.PredicatorsDomain):
    name = "toy"
    model = ToyModel()
    horizon = 3


def test_state_is_sorted_typed_and_dtype_faithful():
    s = _state()
    assert s.names() == ("box0", "box1", "rob") and s.names("box") == ("box0", "box1")
    assert isinstance(s.get("box1", "x"), np.float32) and isinstance(s.get("box0", "x"), np.float64)
    assert s.obj("box1").values[0] == float(np.float32(0.3)) != 0.3
    assert s.obj("box0").values[0] == 0.3
    t = s.set("box1", x=0.1)
    assert t.obj("box1").values[0] == float(np.float32(0.1)) and s.obj("box1").values[0] == float(np.float32(0.3))
    with pytest.raises(KeyError):
        s.get("box0", "nope")
    with pytest.raises(ValueError):
        C.ObjectState("b", BOX, "float16", (0.0, 0.0))
    with pytest.raises(ValueError):
        C.ObjectState("b", BOX, "float64", (0.0,))


def test_state_json_round_trip_and_fixture_format():
    s = _state().with_extra(simulator_state=[0.0, 1.0])
    data = s.to_json()
    assert data["objects"][1] == {"name": "box1", "type": "box", "dtype": "float32", "features": {"x": 0.30000001192092896, "wet": 0.699999988079071}}
    assert data["simulator_state"] == [0.0, 1.0]
    back = C.State.from_json(json.loads(json.dumps(data)), {"box": BOX, "bot": BOT})
    assert back == s and back.allclose(s, atol=0.0)
    assert not s.allclose(s.set("box0", x=0.3 + 1e-8), atol=1e-9)
    assert C.json_float(float("inf")) == "inf"


def test_atoms_parse_and_print():
    a = C.GroundAtom.parse("Covers(block0:block, target0:target)")
    assert a.predicate == "Covers" and a.names == ("block0", "target0") and str(a) == "Covers(block0:block, target0:target)"
    assert str(C.GroundAtom.parse("HandEmpty()")) == "HandEmpty()"
    assert C.snake("OnTable") == "on_table" and C.snake("IsBoxColor") == "is_box_color" and C.snake("Covers") == "covers"


def test_abstract_lists_every_true_atom_sorted():
    m = ToyModel()
    assert m.abstract(_state()) == ["GripperOpen()", "IsWet(box0:box)", "IsWet(box1:box)"]
    assert m.abstract(_state(wet=0.2)) == ["GripperOpen()"]


def test_banks_and_seed_parsing():
    d = ToyDomain()
    assert len(d.episodes("test")) == 500 and len(d.episodes("seed:4")) == 50 and len(d.episodes("seed:0-2", episodes=2)) == 6
    spec = d.episodes("seed:7")[3]
    assert (spec.episode_id, spec.family, spec.seed, spec.horizon) == ("toy/test/seed7/03", "seed7", 7, 3)
    assert d.episodes("train:1")[0].family == "train-seed1"
    # test tasks come from default_rng(S + 10000), train tasks from default_rng(S)
    assert d.task_of(d.episodes("seed:0")[0]).init.obj("box0").values[0] == np.random.default_rng(10000).uniform()
    assert d.task_of(d.episodes("train:0")[0]).init.obj("box0").values[0] == np.random.default_rng(0).uniform()
    for bad in ("seed:", "seed:-1", "seed:5-2", "seed:a", "valid", "train:x"):
        with pytest.raises(DomainError) as e:
            d.episodes(bad)
        assert e.value.exit_code == EXIT_DOMAIN_ERROR
    with pytest.raises(DomainError):
        d.task_of(EpisodeSpec("toy", "x", "x", 3, params={}))


def test_env_success_horizon_and_failure():
    d = ToyDomain()
    spec = d.episodes("seed:0")[0]
    env = d.make_env(spec)
    obs = env.reset()
    assert ("feat", "box1", "x", round(float(np.float32(env.task.init.obj("box1").values[0])) * 10**6)) in obs.facts
    assert ("goal_is_wet", "box0") in obs.facts and ("obj", "rob", "bot") in obs.facts
    assert all(isinstance(v, (int, str)) for f in obs.facts for v in f)
    r = env.execute((PrimitiveCall("dry", (1,)),))
    assert r.success and r.done  # box0 is still wet: the goal holds
    r = env.execute((PrimitiveCall("dry", (0,)),))
    assert not r.success and not r.done
    r = env.execute((PrimitiveCall("dry", (0,)),))
    assert r.feedback == "no-op" and r.done and not r.success  # horizon 3
    env.reset()
    r = env.execute((PrimitiveCall("smash", (0,)),))
    assert r.done and r.invalid and not r.success and "smashed" in r.feedback
    with pytest.raises(DomainError):
        env.execute((PrimitiveCall("fly", (0,)),))
    with pytest.raises(DomainError):
        env.execute((PrimitiveCall("dry", ("x",)),))


def test_action_space_is_float32():
    box = C.ActionSpace((0.0, 1.325), (1.0, 1.375))
    assert box.high[1] == float(np.float32(1.375)) and box.low[1] == float(np.float32(1.325))
    a = box.clip([2.0, 1.0])
    assert a.dtype == np.float32 and list(a) == [np.float32(1.0), np.float32(1.325)]
    assert box.contains(a) and not box.contains(np.array([0.5], dtype=np.float32))


def test_missing_fixture_is_a_domain_error(tmp_path, monkeypatch):
    monkeypatch.setenv(C.FIXTURES_ENV, str(tmp_path))
    C.load_fixture.cache_clear()
    try:
        assert C.fixtures_root() == tmp_path and C.fixture_seeds("cover") == []
        with pytest.raises(DomainError) as e:
            C.load_fixture("cover", 0)
        assert e.value.exit_code == EXIT_DOMAIN_ERROR and str(tmp_path) in str(e.value)
        (tmp_path / "cover").mkdir()
        (tmp_path / "cover" / "seed0.json").write_text("{not json")
        with pytest.raises(DomainError):
            C.load_fixture("cover", 0)
    finally:
        C.load_fixture.cache_clear()


def test_describe_is_in_the_fixture_format():
    d = ToyDomain()
    desc = d.describe(d.episodes("seed:1")[0])
    assert set(desc) >= {"objects", "goal", "init_atoms", "seed", "task_idx", "episode_id"}
    assert desc["goal"] == ["IsWet(box0:box)"] and desc["init_atoms"] == ["GripperOpen()", "IsWet(box0:box)", "IsWet(box1:box)"]
    assert [o["name"] for o in desc["objects"]] == ["box0", "box1", "rob"]
    json.dumps(desc)


class LaidOutModel(C.EnvModel):
    """A model whose primitives are declared as action layouts (as blocks, painting, cover)."""

    name = "laid_out"
    action_space = C.ActionSpace((0.0, 0.0, -1.0, 0.0), (2.0, 1.0, 1.0, 1.0))
    primitive_actions = {"grab": C.PrimitiveAction((0, 1), ((2, 1.0),)), "tint": C.PrimitiveAction((3,))}
    primitives = C.primitive_arities(primitive_actions)
    action_default = (0.5, 0.0, 0.0, 0.0)
    scale = 1000


def test_primitive_actions_lay_out_scaled_args_fixed_values_and_defaults():
    m = LaidOutModel()
    assert m.primitives == {"grab": 2, "tint": 1}
    a = m.action_from_calls((PrimitiveCall("grab", (1500, 250)),), None)
    assert a.dtype == np.float32 and list(a) == [np.float32(1.5), np.float32(0.25), np.float32(1.0), np.float32(0.0)]
    # untouched entries keep the default; out-of-box values are clipped
    assert list(m.action_from_calls((PrimitiveCall("tint", (7000,)),), None)) == [np.float32(0.5), 0.0, 0.0, np.float32(1.0)]
    with pytest.raises(DomainError, match="laid_out: one grab or tint call per step expected"):
        m.action_from_calls((PrimitiveCall("tint", (1,)), PrimitiveCall("tint", (2,))), None)
    with pytest.raises(DomainError, match="no primitive 'fly'"):
        m.action_from_calls((PrimitiveCall("fly", (1,)),), None)
    with pytest.raises(DomainError, match="takes 2 integer argument"):
        m.action_from_calls((PrimitiveCall("grab", (1,)),), None)
    # without a default the action starts at 0; without layouts a model implements it itself
    class NoDefault(LaidOutModel):
        action_default = ()

    assert list(NoDefault().action_from_calls((PrimitiveCall("tint", (500,)),), None)) == [0.0, 0.0, 0.0, np.float32(0.5)]
    with pytest.raises(NotImplementedError):
        C.EnvModel().action_from_calls((PrimitiveCall("tint", (1,)),), None)


def test_feature_dicts_round_trip_and_tolerate_unhashable_extras():
    s = _state()
    d = C.feature_dicts(s)
    assert d["box0"] == {"x": 0.3, "wet": 0.7} and d["rob"] == {"fingers": 1.0}
    assert C.feature_dicts(s) is d  # cached
    back = C.state_from_dicts({**d, "box1": {"x": 0.9, "wet": 0.0}}, s)
    assert back.get("box1", "x") == np.float32(0.9) and back.obj("box1").dtype == "float32" and back.get("box0", "x") == 0.3
    odd = C.State(s.objects, (("trace", [1, 2]),))
    assert C.feature_dicts(odd) == d


@pytest.mark.parametrize("name", ["blocks", "painting", "cover"])
def test_family_primitives_match_their_layouts(name):
    from kintsugi.registry import get_domain

    m = get_domain(name).model
    assert m.primitive_actions and m.primitives == C.primitive_arities(m.primitive_actions)
    assert all(max((*a.slots, *(i for i, _ in a.fixed))) < m.action_space.shape[0] for a in m.primitive_actions.values())
