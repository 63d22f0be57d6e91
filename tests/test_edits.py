"""KBDiff, the applier, the gate and the ledger (issue: typed edits)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kintsugi.checker import check
from kintsugi.edits import OPERATIONS, KBDiff, apply, diff_schema, kb_sha, parse_diff
from kintsugi.errors import DiffError
from kintsugi.gate import gate, load_kb
from kintsugi.ledger import Ledger
from kintsugi.syntax import format_kb
from kintsugi.testing import check_gate, check_type_preservation, kbdiffs
from kintsugi.verifier import Bank, Verifier, accepts

from kb_copies import copy_kitchen_kb

ROOT = Path(__file__).resolve().parents[1]
KB = ROOT / "kb/examples/kitchen.kb"
STATES = sorted((ROOT / "kb/examples/states").glob("*.json"))


@pytest.fixture(scope="module")
def kb():
    return load_kb(KB)


@pytest.fixture
def kb_copy(tmp_path):
    return copy_kitchen_kb(tmp_path)


def D(**kw) -> KBDiff:
    return KBDiff(**kw)


# ------------------------------------------------------------------ malformed diffs


@pytest.mark.parametrize(
    "raw, fragment",
    [
        ("{not json", "not valid JSON"),
        ('["a list"]', "a JSON object"),
        ('{"op": "frobnicate", "layer": "L4", "key": "L4.rule.X"}', "op: Input should be"),
        ('{"op": "add_rule", "layer": "L4", "key": "rule X"}', "not an entry key"),
        ('{"op": "add_rule", "layer": "L4", "key": "L4.rule.X", "bogus": 1}', "Extra inputs"),
    ],
)
def test_malformed_json_is_named(raw, fragment):
    with pytest.raises(DiffError) as e:
        parse_diff(raw)
    assert fragment in str(e.value)


@pytest.mark.parametrize(
    "diff, fragment",
    [
        (dict(op="add_rule", layer="L2", key="L4.rule.X", payload="rule X priority 1 do go(table_1)."), "not admitted on layer L2"),
        (dict(op="add_rule", layer="L4", key="L4.rule.X", payload="rule X priority 1 when nope(R) do go(R)."), "undefined predicate nope/1"),
        (dict(op="add_rule", layer="L4", key="L4.rule.X", payload="rule X priority 1 when unvisited(R), N > 3 do go(R)."), "unsafe-variable"),
        (dict(op="add_rule", layer="L4", key="L4.rule.X", payload="rule X priority 1 when at(R) do fly(R)."), "resolves to no operator or skill"),
        (dict(op="add_rule", layer="L4", key="L4.rule.X", payload="rule X priority 1 when at(R) do go(R"), "does not parse"),
        (dict(op="add_rule", layer="L4", key="L4.rule.Y", payload="rule X priority 1 when at(R) do go(R)."), "defines L4.rule.X, not L4.rule.Y"),
        (dict(op="add_rule", layer="L4", key="L4.rule.OpenHere", payload="rule OpenHere priority 1 when at(R) do go(R)."), "already exists"),
        (dict(op="modify_threshold", layer="L1", key="L1.threshold.patience", payload={"value": 99}), "outside the threshold's bounds"),
        (dict(op="modify_threshold", layer="L1", key="L1.threshold.nope", payload={"value": 3}), "no entry L1.threshold.nope"),
        (dict(op="remove_rule", layer="L4", key="L4.rule.SearchUnvisited"), "does not type-check"),
        (dict(op="remove_precondition", layer="L3", key="L3.operator.go", payload="at(R)"), "not preconditions of go"),
        (dict(op="update_source_metadata", layer="S0", key="S0.raw.arrived", payload={"doc": "x", "types": ["int"]}), "signatures are read-only"),
        (dict(op="add_object_fact", layer="L2", key="L2.relation.likely_in", payload="likely_in(mug, 3, cabinet)."), "type-mismatch"),
    ],
)
def test_applier_rejections_name_the_problem(kb, diff, fragment):
    with pytest.raises(DiffError) as e:
        apply(kb, D(**diff))
    assert fragment in str(e.value), str(e.value)
    assert e.value.reason == "apply_failed"


def test_every_operation_has_a_working_example(kb):
    examples = [
        D(op="add_predicate", layer="L1", key="L1.pred.near_goal", payload="pred near_goal(recep) { near_goal(R) :- goal(_, _, R), at(R). }"),
        D(op="add_predicate", layer="L0", key="L0.ground.seen_any", payload="ground seen_any { seen_any :- sees(_, _, _). }"),
        D(op="modify_threshold", layer="L1", key="L1.threshold.patience", payload={"value": 8}),
        D(op="modify_predicate", layer="L1", key="L1.pred.hands_free", payload="pred hands_free { hands_free :- not held(_, _), not holding(_, _). }"),
        D(op="add_rule", layer="L4", key="L4.rule.Wander", payload="rule Wander priority 1 when rtype_of(R, _) do go(R)."),
        D(op="remove_rule", layer="L5", key="L5.recovery.LookAgain"),
        D(op="modify_rule_guard", layer="L4", key="L4.rule.SearchUnvisited", path="guard", payload="unvisited(R), not closed_seen(R)"),
        D(op="modify_priority", layer="L4", key="L4.rule.SearchUnvisited", path="priority", payload={"priority": 31}),
        D(op="add_skill", layer="L3", key="L3.skill.LOOK", payload='skill LOOK = command("look").'),
        D(op="extend_skill_body", layer="L3", key="L3.skill.OPEN", payload='command("look")'),
        D(op="add_object_fact", layer="L2", key="L2.relation.likely_in", payload="likely_in(mug, counter, 3)."),
        D(op="add_object_fact", layer="L2", key="L2.object.spare", payload="object spare : kind."),
        D(op="update_affordance", layer="L2", key="L2.affordance.tool_for", payload={"add": "tool_for(clean, sink).", "remove": "tool_for(heat, microwave)."}),
        D(op="add_operator_schema", layer="L3", key="L3.operator.look", payload="operator look skill LOOK."),
        D(op="add_precondition", layer="L3", key="L3.operator.go", payload="not closed_here(R)"),
        D(op="remove_precondition", layer="L3", key="L3.operator.go", payload="not at(R)"),
        D(op="add_effect", layer="L3", key="L3.operator.open", payload="visited(R)"),
        D(op="add_policy_schema", layer="L4", key="L4.rule.A1", payload="rule A1 priority 2 when unvisited(R) do go(R).\nrule A2 priority 3 when unvisited(R) do go(R)."),
        D(op="add_monitor", layer="L5", key="L5.monitor.idle", payload="threshold idle_steps = 12 in [4, 30].\nmonitor idle priority 5 when stall(N), N > idle_steps recover SearchUnvisited."),
        D(op="add_recovery_rule", layer="L5", key="L5.recovery.Retry", payload="recovery Retry for stuck priority 36 when unvisited(R) do go(R)."),
        D(op="add_task_schema", layer="L7", key="L7.task.tidy", payload="task tidy(T: otype, D: recep) when goal(place, T, D)\n  step fetch : GrabTarget\n  done seen(_, T, D)."),
        D(op="update_decomposition", layer="L7", key="L7.task.place_task", payload="step fetch : GrabTarget until held(_, T) step go : TransportToGoal until at(D) step deliver : DepositAtGoal"),
        D(op="add_terminal_condition", layer="L7", key="L7.task.place_task", payload="seen(_, T, D), not held(_, _)"),
        D(op="update_source_metadata", layer="S0", key="S0.raw.arrived", payload={"doc": "arrival line"}),
    ]
    needs_skill = {"L3.operator.look"}
    covered = set()
    base = kb
    for d in examples:
        add_skill = next(x for x in examples if x.op == "add_skill")
        target = base if d.key not in needs_skill else apply(base, add_skill)[0]
        new, audit = apply(target, d)
        check(new)
        covered.add(d.op)
        assert audit.op == d.op and audit.new_sha == kb_sha(new) and (audit.after or audit.before)
    assert covered == set(OPERATIONS)


def test_a_monitor_has_its_priority_and_trigger_edited(kb):
    """The fault classes swap monitor priorities and drop trigger literals; the inverse edits exist."""
    from kintsugi.engine import Engine

    new, audit = apply(kb, D(op="modify_priority", layer="L5", key="L5.monitor.stuck", path="priority", payload={"priority": 40}))
    assert new.get("L5.monitor.stuck").priority == 40 and audit.before != audit.after
    new, _ = apply(new, D(op="modify_rule_guard", layer="L5", key="L5.monitor.bad_command", path="guard", payload="nothing_happens, at(R), closed_seen(R)"))
    m = new.get("L5.monitor.bad_command")
    assert [l.dsl() for l in m.trigger] == ["nothing_happens", "at(R)", "closed_seen(R)"] and m.recover_action is not None
    Engine(check(new))  # type-checks and compiles
    assert "monitor bad_command priority 99 when nothing_happens, at(R), closed_seen(R) recover do open(R)." in format_kb(new)
    with pytest.raises(DiffError, match="not admitted on layer L1"):
        apply(kb, D(op="modify_rule_guard", layer="L1", key="L1.threshold.patience", path="guard", payload="at(R)"))


def test_apply_is_pure_and_deterministic(kb):
    d = D(op="modify_threshold", layer="L1", key="L1.threshold.patience", payload={"value": 9})
    before = format_kb(kb)
    a, audit_a = apply(kb, d)
    b, audit_b = apply(kb, d)
    assert format_kb(a) == format_kb(b) and audit_a == audit_b
    assert format_kb(kb) == before
    assert "threshold patience = 6" in audit_a.before and "threshold patience = 9" in audit_a.after


def test_schema_lists_every_operation():
    schema = diff_schema()
    assert set(schema["properties"]) >= {"op", "layer", "key", "payload", "rationale", "expected_effect", "evidence"}
    for op in OPERATIONS:
        assert op in schema["description"]
    json.dumps(schema)


# ------------------------------------------------------------------ acceptance rule


@given(st.integers(0, 5), st.integers(0, 5), st.integers(0, 5), st.integers(0, 5), st.one_of(st.none(), st.integers(-3, 3)), st.integers(-3, 3))
def test_acceptance_rule_exactly(p0, p1, f0, f1, h0, h1):
    ok, reason = accepts(p0, p1, f0, f1, h0, None if h0 is None else h1)
    expected = p1 >= p0 and (f1 > f0 or (f1 == f0 and h0 is not None and h1 > h0))
    assert ok == expected
    if not ok:
        assert reason in ("focused_failed", "regression_failed")


# ------------------------------------------------------------------ property tests over the real gate

#: diffs over the kitchen KB's own vocabulary, valid and deliberately invalid (kintsugi.testing)
diffs = kbdiffs(KB)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(diffs)
def test_type_preservation(kb, diff):
    """(1) any diff the applier accepts yields a KB that passes the checker."""
    check_type_preservation(kb, diff)


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kbdiffs(KB, valid=False))
def test_invalid_diffs_are_refused_with_a_reason(kb, diff):
    with pytest.raises(DiffError) as e:
        apply(kb, diff)
    assert e.value.reason == "apply_failed" and str(e.value)


def test_valid_diffs_mostly_apply(kb):
    """The valid half of the strategy is not vacuous: most of its diffs pass the applier."""
    seen = {"applied": 0, "refused": 0}

    @settings(max_examples=60, deadline=None, derandomize=True, database=None)
    @given(kbdiffs(KB, valid=True))
    def draw(diff):
        seen["applied" if check_type_preservation(kb, diff) is not None else "refused"] += 1

    draw()
    assert seen["applied"] >= 0.6 * (seen["applied"] + seen["refused"]), seen


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(diffs)
def test_gate_monotonicity_and_rejections_do_not_change_deployment(tmp_path_factory, diff):
    """(2) every accepted edit has protected non-decreasing and focused improving (or equal
    with health improving); (3) after a rejected or failing diff the deployed KB and its
    decisions are byte-identical to before."""
    folder = tmp_path_factory.mktemp("gate")
    kb = copy_kitchen_kb(folder)
    ledger = Ledger(folder / "ledger.sqlite")
    verifier = Verifier("kitchen", Bank("kitchen", "smoke"), Bank("kitchen", "seed:6-11"), health="steps", smoke=2)
    check_gate(kb, diff, verifier, ledger, states=STATES, name="kitchen")
    assert ledger.budget()["attempted"] == 1


def test_accepted_edit_is_deployed_and_rollback_restores(kb_copy, tmp_path):
    ledger = Ledger(tmp_path / "l.sqlite")
    verifier = Verifier("kitchen", Bank("kitchen", "smoke"), Bank("kitchen", "smoke"), health="steps", smoke=1)
    original = load_kb(kb_copy)
    # make the policy worse first (a direct write, as a human might), then let the gate repair it
    weak, _ = apply(original, D(op="remove_rule", layer="L4", key="L4.rule.SearchPrior"))
    from kintsugi.edits import write_kb_atomic

    write_kb_atomic(kb_copy, weak)
    fix = D(op="add_rule", layer="L4", key="L4.rule.SearchPrior",
            payload="rule SearchPrior priority 40 when best_prior(N), prior_place(R, N) do go(R).",
            rationale="priors find the target sooner", expected_effect="fewer steps")
    r = gate(kb_copy, fix, verifier, ledger, name="kitchen")
    assert r.decision == "kept", r.feedback()
    assert ledger.head("kitchen") == kb_sha(load_kb(kb_copy))
    assert ledger.budget() == {"attempted": 1, "apply_failed": 0, "verifier_rejected": 0, "accepted": 1, "eval_episodes": r.verdict.eval_episodes}
    first = ledger.proposals()[0]["base_sha"]
    ledger.rollback("kitchen", first[:10])
    assert ledger.head("kitchen") == first
    assert [e["kind"] for e in ledger.events()] == ["init", "accept", "rollback"]


def test_apply_failed_is_recorded_with_message(kb_copy, tmp_path):
    ledger = Ledger(tmp_path / "l.sqlite")
    verifier = Verifier("kitchen", Bank("kitchen", "smoke"), Bank("kitchen", "smoke"), smoke=1)
    before = kb_copy.read_bytes()
    r = gate(kb_copy, D(op="add_rule", layer="L4", key="L4.rule.X", payload="rule X priority 1 when nope(R) do go(R)."), verifier, ledger, name="kitchen")
    assert r.decision == "apply_failed" and "undefined predicate nope/1" in r.feedback()
    assert kb_copy.read_bytes() == before
    assert ledger.proposals()[0]["message"]


CRASH_SCRIPT = r"""
import sys, time
from kintsugi.edits import KBDiff
from kintsugi.gate import gate
from kintsugi.ledger import Ledger
from kintsugi import verifier as V

slow = V.Verifier._evaluate
def evaluate(self, kb, bank):
    print("verifying", flush=True)
    time.sleep(30)
    return slow(self, kb, bank)
V.Verifier._evaluate = evaluate
diff = KBDiff(op="modify_priority", layer="L4", key="L4.rule.SearchUnvisited", payload={"priority": 41})
gate(sys.argv[1], diff, V.Verifier("kitchen", V.Bank("kitchen", "smoke"), V.Bank("kitchen", "smoke"), smoke=1), Ledger(sys.argv[2]), name="kitchen")
"""


def test_kill_during_verification_leaves_no_half_written_state(kb_copy, tmp_path):
    before = kb_copy.read_bytes()
    ledger_path = tmp_path / "ledger.sqlite"
    proc = subprocess.Popen([sys.executable, "-c", CRASH_SCRIPT, str(kb_copy), str(ledger_path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "verifying"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    assert kb_copy.read_bytes() == before
    assert not [p for p in kb_copy.parent.iterdir() if p.name.endswith(".tmp")]
    ledger = Ledger(ledger_path)
    assert ledger.integrity_problems() == []
    assert ledger.budget()["accepted"] == 0
    check(load_kb(kb_copy))
