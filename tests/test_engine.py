"""The executor: decisions, proofs, why-not, caching, state validation, determinism."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from kintsugi.engine import Engine, State, load_state, parse_asp_state, trace_within_kb
from kintsugi.errors import StateError
from kintsugi.syntax import kb_from_text

ROOT = Path(__file__).resolve().parents[1]
STATES = sorted((ROOT / "kb" / "examples" / "states").glob("*.json"))

SMALL = """
type place.
raw obs_at(place).
raw door(place, place).
primitive command(str).
field at(place) {
  at(P) :- obs_at(P).
  at(P) :- prev at(P), not moved.
}
ground moved { moved :- obs_at(_). }
pred reach(place) {
  reach(P) :- at(P).
  reach(Q) :- reach(P), door(P, Q).
}
skill GO(P: place) = command("go to {P}").
operator go(P: place) pre reach(P), not at(P) eff at(P) skill GO(P).
rule Far priority 20 when reach(P), P = yard do go(P).
rule Any priority 10 when door(_, P) do go(P).
rule Also priority 10 when door(P, _) do go(P).
"""


@pytest.fixture(scope="module")
def small():
    return Engine(kb_from_text(SMALL, "small.kb"))


def test_priority_order_and_argument_tie_break(small):
    d = small.decide(State.of([("obs_at", "a"), ("door", "a", "c"), ("door", "a", "b")]))
    # Far cannot fire (no yard); Any and Also tie on priority, Any is declared first;
    # among Any's instances go(b) < go(c) in clingo's symbol order
    assert d.status == "action" and d.action == "go(b)" and d.rule == "Any"
    assert d.calls[0].args == ("go to b",)


def test_proof_reaches_state_facts_and_stays_in_the_kb(small):
    d = small.decide(State.of([("obs_at", "a"), ("door", "a", "b"), ("door", "b", "yard")]))
    assert d.action == "go(yard)" and d.rule_key == "L4.rule.Far"
    kinds = {n.kind for n in d.trace.walk()}
    assert {"action", "derived", "fact", "absent", "compare"} <= kinds
    leaves = [n for n in d.trace.walk() if not n.children]
    assert all(n.kind in ("fact", "prev", "absent", "compare") for n in leaves)
    assert trace_within_kb(d, small.kb) == []


def test_prev_fields_persist(small):
    d = small.decide(State.of([("door", "a", "b")], [("at", "a")]))
    assert ("at", "a") in d.fields and d.action == "go(b)"
    assert ("did", ["go", "b"]) in d.fields
    assert any(n.kind == "prev" for n in d.trace.walk())


def test_no_action_is_a_decision_with_why_not(small):
    d = small.decide(State.of([("obs_at", "a")]), why_not=True)
    assert d.status == "none" and d.action is None
    assert {w.name for w in d.why_not} == {"Far", "Any", "Also"}
    assert all(w.literal for w in d.why_not)


def test_why_not_lists_only_higher_ranked_rules(small):
    d = small.decide(State.of([("obs_at", "a"), ("door", "a", "b")]), why_not=True)
    assert [w.name for w in d.why_not] == ["Far"]


def test_cache_returns_identical_decision(small):
    s = State.of([("obs_at", "a"), ("door", "a", "b")])
    first = small.decide(s)
    hits = small.stats["cache_hits"]
    again = small.decide(State.of([("door", "a", "b"), ("obs_at", "a")]))
    assert again is first and small.stats["cache_hits"] == hits + 1


@pytest.mark.parametrize(
    "state, fragment",
    [
        (State.of([("nowhere", "a")]), "not a declared S0 raw fact"),
        (State.of([("door", "a")]), "takes 2 argument(s)"),
        (State.of([("obs_at", 3)]), "must be a place symbol"),
        (State.of([], [("reach", "a")]), "not a declared L0 field"),
    ],
)
def test_bad_states_are_state_errors(small, state, fragment):
    with pytest.raises(StateError) as e:
        small.decide(state)
    assert fragment in str(e.value)


def test_state_files(tmp_path):
    p = tmp_path / "s.json"
    p.write_text('{"facts": [["obs_at", "a"]], "prev": [["at", "b"]]}')
    assert load_state(p) == State.of([("obs_at", "a")], [("at", "b")])
    q = tmp_path / "s.lp"
    q.write_text("obs_at(a). prev(at(b)).")
    assert load_state(q) == load_state(p)
    bad = tmp_path / "bad.json"
    bad.write_text('{"facts": [1]}')
    with pytest.raises(StateError):
        load_state(bad)
    with pytest.raises(StateError):
        parse_asp_state("p(X) :- q(X).")


@pytest.mark.parametrize("path", STATES, ids=[p.name for p in STATES])
def test_example_states_solve_within_kb(kitchen_engine, path):
    d = kitchen_engine.decide(load_state(path), why_not=True)
    assert d.status == "action"
    assert trace_within_kb(d, kitchen_engine.kb) == []


def _solve(seed: str, fmt: str, state: Path) -> bytes:
    env = dict(os.environ, PYTHONHASHSEED=seed)
    cmd = [sys.executable, "-m", "kintsugi.cli", "solve", str(ROOT / "kb/examples/kitchen.kb"), "--state", str(state), "--why-not", "--format", fmt]
    return subprocess.run(cmd, env=env, capture_output=True, check=True).stdout


@pytest.mark.parametrize("fmt", ["text", "json"])
def test_solve_is_byte_identical_across_hash_seeds(fmt):
    state = ROOT / "kb/examples/states/deposit.json"
    outs = {_solve(seed, fmt, state) for seed in ("0", "1", "4242")}
    assert len(outs) == 1
    if fmt == "json":
        data = json.loads(outs.pop())
        assert data["action"] == "put(mug_1,fridge_1)" and data["rule_key"] == "L4.rule.DepositAtGoal"


def test_compiled_program_is_deterministic(kitchen_engine):
    from kintsugi.compiler import compile_kb
    from kintsugi.checker import check

    texts = {compile_kb(check(kitchen_engine.kb)).asp() for _ in range(3)}
    assert len(texts) == 1
