"""kintsugi.testing: the strategies draw what they promise, the helpers fail when they should."""

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from kintsugi.edits import KBDiff, apply
from kintsugi.engine import Engine
from kintsugi.errors import DiffError
from kintsugi.gate import load_kb
from kintsugi.testing import INVALID_KINDS, GeneratedKB, assert_decides, assert_never, declared_domains, kbdiffs, kbs, states

ROOT = Path(__file__).resolve().parents[1]
KB = ROOT / "kb/examples/kitchen.kb"
ENGINE = Engine.from_file(KB)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(states(KB))
def test_states_match_the_signatures(state):
    ENGINE.validate(state)  # raises StateError on an undeclared predicate, arity or type
    assert all(f[0] != "did" for f in state.facts)
    assert [f for f in state.prev if f[0] == "did"] == [] or len([f for f in state.prev if f[0] == "did"]) == 1


def test_declared_domains_come_from_the_kb():
    d = declared_domains(KB)
    assert d["kind"] == ["clean", "heat", "place"]  # object declarations
    assert {"fridge", "microwave", "sink"} <= set(d["rtype"])  # constants of L2 relation facts
    assert d["recep"] == ["recep_1", "recep_2"]  # nothing declared: generated names


@settings(max_examples=30, deadline=None)
@given(states(KB, only=["arrived"], fields=(), did=0.0, domains={"recep": ["a_1", "b_1"]}))
def test_states_options_restrict(state):
    assert {f[0] for f in state.facts} <= {"arrived"} and state.prev == ()
    assert {f[1] for f in state.facts} <= {"a_1", "b_1"}


@pytest.mark.slow  # hypothesis.find shrinking ran for many minutes on a clean CI machine
def test_states_shrink_towards_few_facts():
    from hypothesis import find

    s = find(states(KB), lambda s: any(f[0] == "holding" for f in s.facts))
    assert len(s.facts) == 1 and s.facts[0][0] == "holding" and s.prev == ()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(kbs())
def test_kbs_type_check(gen):
    assert isinstance(gen, GeneratedKB)
    Engine(gen.checked())


def test_kbdiffs_cover_the_invalid_kinds():
    seen = set()
    msgs = []
    kb = load_kb(KB)

    @settings(max_examples=200, deadline=None, derandomize=True, database=None)
    @given(kbdiffs(KB, valid=False))
    def draw(diff):
        with pytest.raises(DiffError) as e:
            apply(kb, diff)
        msg = str(e.value)
        msgs.append(msg[:90])
        for kind, fragment in (("undefined_predicate", "undefined predicate nope_never"), ("unsafe_variable", "Unbound"),
                               ("syntax", "does not parse"), ("wrong_layer", "not admitted on layer"), ("duplicate", "already exists"),
                               ("unknown_key", "NoSuchRule"), ("threshold_out_of_bounds", "outside the threshold's bounds"),
                               ("unknown_action", "no_such_action"), ("unknown_precondition", "not preconditions of")):
            if fragment in msg:
                seen.add(kind)

    draw()
    assert seen == set(INVALID_KINDS), (set(INVALID_KINDS) - seen, msgs[:40])


def test_assert_decides():
    d = assert_decides(KB, ROOT / "kb/examples/states/deposit.json", "put(mug_1, fridge_1)", rule="DepositAtGoal")
    assert d.rule_key == "L4.rule.DepositAtGoal"
    with pytest.raises(AssertionError, match="expected 'go\\(fridge_1\\)'"):
        assert_decides(KB, ROOT / "kb/examples/states/deposit.json", "go(fridge_1)")
    with pytest.raises(AssertionError, match="expected 'SearchPrior'"):
        assert_decides(KB, ROOT / "kb/examples/states/deposit.json", "put(mug_1,fridge_1)", rule="SearchPrior")


def test_assert_never_on_a_list_and_a_strategy():
    assert_never(KB, [ROOT / "kb/examples/states/start.json"], lambda s, d: d.status != "action")
    with pytest.raises(AssertionError, match="holds for this state"):
        assert_never(KB, [ROOT / "kb/examples/states/deposit.json"], lambda s, d: d.rule == "DepositAtGoal")
    def goes_somewhere(state, decision):
        return (decision.action or "").startswith("go(")

    with pytest.raises(AssertionError, match="goes_somewhere holds") as e:
        assert_never(KB, states(KB, only=["recep", "arrived"], fields=(), did=0.0), goes_somewhere, max_examples=100)
    assert "Falsifying example" in str(e.value) or "proof:" in str(e.value)


@pytest.mark.kintsugi_kb("kb/examples/kitchen.kb")
def test_fixture_from_marker(kintsugi_kb):
    assert isinstance(kintsugi_kb, Engine) and kintsugi_kb.kb.name == "kitchen"


@pytest.mark.parametrize("kintsugi_kb", ["kb/examples/kitchen.kb", "kb/examples/kitchen_scaffold.kb"], indirect=True)
def test_fixture_indirect(kintsugi_kb, kb_loader, request):
    path = request.node.callspec.params["kintsugi_kb"]
    assert kintsugi_kb is kb_loader(path) and kintsugi_kb.kb.name == Path(path).stem


# the TextCraft KB is in since its demand closure is bounded: states(kb) used to find cyclic
# recipes on which its grounding never ended (docs/TESTING.md)
@pytest.mark.parametrize("kb", ["kb/metaworld/metaworld.kb", "kb/alfworld/alfworld.kb", "kb/textcraft/textcraft.kb"])
def test_strategies_work_on_the_shipped_kbs(kb):
    eng = Engine.from_file(ROOT / kb)

    @settings(max_examples=10, deadline=None, database=None, derandomize=True)
    @given(states(ROOT / kb), kbdiffs(ROOT / kb))
    def run(state, diff):
        eng.validate(state)
        assert eng.decide(state).status in ("action", "none", "done")
        try:
            apply(eng.kb, diff)
        except DiffError as e:
            assert str(e)

    run()
