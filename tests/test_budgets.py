"""Budgets: a runaway grounding comes back in seconds with an EngineError naming its entries;
the gate rejects an edit whose rollouts exceed a budget (budget_exceeded) and leaves the KB
and the ledger consistent; the applier refuses edits that make recursion unbounded."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import clingo
import pytest

from kintsugi.budgets import Budgets, call_guarded
from kintsugi.engine import Engine, State
from kintsugi.errors import BudgetError, DiffError, EngineError
from kintsugi.syntax import format_kb, kb_from_text

HEADER = """kb runaway.
type place.
raw at(place).
raw tick(int).
primitive command(str).
skill GO(P: place) = command("go {P}").
operator go(P: place) pre at(P) skill GO(P).
"""
RUNAWAY = HEADER + "pred c(int) {\n  c(N) :- tick(N).\n  c(N + 1) :- c(N).\n}\nrule R priority 1 when c(5), at(P) do go(P).\n"
STATE = State.of([("tick", 1), ("at", "a")])


def test_runaway_recursion_comes_back_with_an_error_naming_the_entry():
    engine = Engine(kb_from_text(RUNAWAY, "runaway.kb"))
    t0 = time.monotonic()
    with pytest.raises(EngineError) as e:
        call_guarded(engine, Budgets(grounding_s=1.0), lambda: engine.decide(STATE))
    assert time.monotonic() - t0 < 6
    assert isinstance(e.value, BudgetError) and e.value.budget == "grounding_wall"
    assert e.value.entries == ("L1.pred.c",) and "L1.pred.c" in str(e.value) and "grounding budget exceeded" in str(e.value)
    # the process is usable afterwards: a fresh engine decides a bounded KB
    ok = Engine(kb_from_text(RUNAWAY.replace("c(N + 1) :- c(N).", "c(N + 1) :- c(N), N < 9."), "ok.kb"))
    assert call_guarded(ok, Budgets(grounding_s=1.0), lambda: ok.decide(STATE)).action == "go(a)"


def test_memory_budget_stops_clingo_inside_its_grounder():
    """The data limit makes clingo's own allocations fail: the grounder returns."""
    engine = Engine(kb_from_text(RUNAWAY, "runaway.kb"))
    ctl = clingo.Control(["--warn=none"])
    ctl.add("base", [], "tick(1). c(N) :- tick(N). c(N + 1) :- c(N), tick(_).")
    t0 = time.monotonic()
    with pytest.raises(BudgetError) as e:
        call_guarded(engine, Budgets(grounding_s=None, grounding_mb=64), lambda: ctl.ground([("base", [])]))
    assert time.monotonic() - t0 < 30
    assert e.value.budget == "grounding_memory" and "64 MB" in str(e.value)


def test_guard_leaves_no_trace_on_decisions_within_budget():
    ok = Engine(kb_from_text(RUNAWAY.replace("c(N + 1) :- c(N).", "c(N + 1) :- c(N), N < 9."), "ok.kb"))
    import resource

    before = resource.getrlimit(resource.RLIMIT_DATA)
    for i in range(50):
        d = call_guarded(ok, Budgets(grounding_s=0.5), lambda: ok.decide(State.of([("tick", i % 7), ("at", "a")])))
        assert d.status in ("action", "none")
    assert resource.getrlimit(resource.RLIMIT_DATA) == before
    time.sleep(0.7)  # a deadline that passes after its decision ended raises nothing later
    assert sum(range(10)) == 45


@pytest.mark.parametrize("exc", [ValueError("boom"), EngineError("bad state"), KeyboardInterrupt()])
def test_an_error_inside_the_decision_leaves_no_guard_behind(exc):
    """An exception out of the guarded call passes through unchanged, and the data limit and the
    watchdog are withdrawn first: nothing fires later, anywhere else in the thread."""
    import resource

    ok = Engine(kb_from_text(RUNAWAY.replace("c(N + 1) :- c(N).", "c(N + 1) :- c(N), N < 9."), "ok.kb"))
    before = resource.getrlimit(resource.RLIMIT_DATA)

    def boom():
        raise exc

    with pytest.raises(type(exc)):
        call_guarded(ok, Budgets(grounding_s=0.3, grounding_mb=512), boom)
    assert resource.getrlimit(resource.RLIMIT_DATA) == before
    time.sleep(0.8)  # the deadline passes: no stray timeout lands here
    assert resource.getrlimit(resource.RLIMIT_DATA) == before
    assert call_guarded(ok, Budgets(grounding_s=0.3), lambda: ok.decide(STATE)).action == "go(a)"


def test_one_thread_holds_the_guard_and_a_nested_call_keeps_it():
    """The data limit is per process: while one thread's decision is guarded, another
    thread's runs unguarded; the guarding thread may re-enter, and only its outer call gives
    the guard back."""
    import threading

    from kintsugi import budgets as B

    ok = Engine(kb_from_text(RUNAWAY.replace("c(N + 1) :- c(N).", "c(N + 1) :- c(N), N < 9."), "ok.kb"))
    inside, release = threading.Event(), threading.Event()
    seen: dict = {}

    def fn():
        seen["owner"] = B._OWNER
        call_guarded(ok, Budgets(grounding_s=5.0), lambda: ok.decide(STATE))  # nested, same thread
        seen["after_nested"] = B._OWNER
        inside.set()
        release.wait(10)
        return 1

    t = threading.Thread(target=lambda: call_guarded(ok, Budgets(grounding_s=5.0), fn))
    t.start()
    assert inside.wait(10)
    seen["other"] = call_guarded(ok, Budgets(grounding_s=5.0), lambda: B._OWNER)  # unguarded: the guard is t's
    release.set()
    t.join(10)
    assert seen["owner"] == seen["after_nested"] == seen["other"] == t.ident
    assert B._OWNER is None


def test_solve_cli_returns_in_seconds_on_runaway_recursion(tmp_path):
    kb = tmp_path / "runaway.kb"
    kb.write_text(RUNAWAY, encoding="utf-8")
    state = tmp_path / "s.json"
    state.write_text(json.dumps({"facts": [["tick", 1], ["at", "a"]]}), encoding="utf-8")
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "kintsugi.cli", "solve", str(kb), "--state", str(state)], capture_output=True, text=True, timeout=120)
    assert time.monotonic() - t0 < 60
    assert r.returncode == 2 and "grounding budget exceeded" in r.stderr and "L1.pred.c" in r.stderr


def test_run_records_a_budget_error_and_goes_on(tmp_path):
    """In a worker process: the runaway episode fails with the error, the run completes."""
    from kintsugi.backends import BackendConfig
    from kintsugi.gate import load_kb
    from kintsugi.registry import get_domain
    from kintsugi.runner import run_bank, summarize

    from conftest import EXAMPLE_KB

    text = format_kb(load_kb(EXAMPLE_KB)) + "\npred c(int) {\n  c(0) :- recep(_, _).\n  c(N + 1) :- c(N).\n}\nrule Count priority 999 when c(5), recep(R, _) do go(R).\n"
    kb = tmp_path / "k.kb"
    kb.write_text(text, encoding="utf-8")
    specs = get_domain("kitchen").episodes("smoke")[:2]
    recs = run_bank("kitchen", specs, str(kb), backend=BackendConfig(workers=2, budgets=Budgets(grounding_s=1.0)), progress=False)
    assert all(r.error_kind == "budget" and "L1.pred.c" in r.error for r in recs)
    assert summarize(recs)["errored"] == 2


# ------------------------------------------------------------------ the gate


SLOW_DIFF = {
    "op": "add_policy_schema",
    "layer": "L4",
    "key": "L4.rule.Count",
    # bounded, so the checker and the applier accept it, but far too large to ground
    "payload": "pred big(int) {\n  big(0) :- recep(_, _).\n  big(N + 1) :- big(N), N < 100000000.\n}\nrule Count priority 999 when big(7), recep(R, _) do go(R).",
}


@pytest.mark.parametrize("smoke", [1, 0])
def test_gate_rejects_budget_exceeded_and_keeps_kb_and_ledger_consistent(tmp_path, root, smoke):
    from kintsugi.backends import BackendConfig
    from kintsugi.edits import parse_diff
    from kintsugi.gate import gate, load_kb
    from kintsugi.ledger import Ledger
    from kintsugi.verifier import Bank, Verifier

    kb = tmp_path / "kitchen.kb"
    kb.write_text(format_kb(load_kb(root / "kb/examples/kitchen.kb")), encoding="utf-8")
    before = kb.read_bytes()
    ledger = Ledger(str(tmp_path / "ledger.db"))
    verifier = Verifier(
        "kitchen", Bank("kitchen", "smoke", 2), Bank("kitchen", "smoke", 2), smoke=smoke,
        backend=BackendConfig(workers=1, budgets=Budgets(grounding_s=1.0)),
    )
    result = gate(kb, parse_diff(SLOW_DIFF), verifier, ledger, name="kitchen")
    assert (result.decision, result.reason) == ("verifier_rejected", "budget_exceeded")
    assert "grounding budget exceeded" in result.message
    assert kb.read_bytes() == before
    p = ledger.proposal(result.proposal_id)
    assert (p["decision"], p["reason"]) == ("verifier_rejected", "budget_exceeded")
    assert ledger.head("kitchen") == p["base_sha"]
    assert ledger.budget()["verifier_rejected"] == 1 and ledger.budget()["accepted"] == 0


# ------------------------------------------------------------------ the applier


def _add(payload: str):
    from kintsugi.edits import apply, parse_diff
    from kintsugi.gate import load_kb

    from conftest import EXAMPLE_KB

    return apply(load_kb(EXAMPLE_KB), parse_diff({"op": "add_predicate", "layer": "L1", "key": "L1.pred.cnt", "payload": payload}))


@pytest.mark.parametrize(
    "payload",
    [
        "pred cnt(int) { cnt(0) :- arrived(_). cnt(N + 1) :- cnt(N). }",
        "pred cnt(int) { cnt(0) :- arrived(_). cnt(N + 1) :- cnt(N), N > 0. }",  # bounded the wrong way
        "pred cnt(int) { cnt(0) :- arrived(_). cnt(N - 1) :- cnt(N), N < 9. }",
        "pred cnt(int) { cnt(0) :- arrived(_). cnt(M) :- cnt(N), M = N + 1. }",
        "pred cnt(any) { cnt(a) :- arrived(_). cnt(f(X)) :- cnt(X). }",
    ],
)
def test_applier_refuses_unbounded_recursion(payload):
    with pytest.raises(DiffError) as e:
        _add(payload)
    assert e.value.reason == "apply_failed" and "unbounded-recursion" in str(e.value) and "L1.pred.cnt" in str(e.value)


@pytest.mark.parametrize(
    "payload",
    [
        "pred cnt(int) { cnt(0) :- arrived(_). cnt(N + 1) :- cnt(N), N < 9. }",
        "pred cnt(int) { cnt(0) :- arrived(_). cnt(N - 1) :- cnt(N), N > -9. }",
        "pred cnt(int) { cnt(0) :- arrived(_). cnt(N + 1) :- cnt(N), 9 >= N. }",
    ],
)
def test_applier_accepts_recursion_bounded_in_the_right_direction(payload):
    new, audit = _add(payload)
    assert "L1.pred.cnt" in new.keys()
