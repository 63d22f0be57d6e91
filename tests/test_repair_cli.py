"""`kintsugi repair` on the command line: the in-process gate by default (the pool gate on
request), the same ledger records, progress on stderr, clear errors and exit codes."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

from kintsugi.cli import main
from kintsugi.gate import load_kb
from kintsugi.ledger import Ledger
from kintsugi.syntax import format_kb

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT / "kb/examples/kitchen.kb"
FOCUS, PROTECT = "seed:0-29", "seed:30-41"


def swapped(tmp_path: Path) -> Path:
    """Fault: DepositAtGoal (90) and GoToTarget (50) swap priorities (the agent walks on to
    the next target instead of putting down what it carries)."""
    kb = load_kb(KITCHEN)
    pri = {e.key: e.priority for e in kb.entries if e.key in ("L4.rule.DepositAtGoal", "L4.rule.GoToTarget")}
    assert len(pri) == 2
    other = {"L4.rule.DepositAtGoal": "L4.rule.GoToTarget", "L4.rule.GoToTarget": "L4.rule.DepositAtGoal"}
    ents = tuple(replace(e, priority=pri[other[e.key]]) if e.key in other else e for e in kb.entries)
    path = tmp_path / "faulty.kb"
    path.write_text(format_kb(kb.replace_entries(ents)), encoding="utf-8")
    return path


def _repair(tmp_path, faulty, *extra, run="run"):
    return main([
        "repair", str(faulty), "--domain", "kitchen", "--focus", FOCUS, "--protect", PROTECT, "--budget-episodes", "200",
        "--rounds", "4", "--smoke", "1", "--workers", "1", "--run-dir", str(tmp_path / run), *extra,
    ])


def test_repair_uses_the_in_process_gate_and_records_every_candidate(tmp_path, capsys):
    faulty = swapped(tmp_path)
    out = tmp_path / "repaired.kb"
    code = _repair(tmp_path, faulty, "-o", str(out))
    cap = capsys.readouterr()
    report = json.loads(cap.out)
    assert report["gate"] == "local"
    assert report["focus_before"][0] < 30  # the fault matters on the focus bank
    assert code == 0 and report["final_focus"] == [30, 30]
    assert report["budget"]["accepted"] >= 1 and report["budget"]["eval_episodes"] <= 200 + 60
    # progress on stderr: what runs, then each round with the gate's decision
    assert "gate local" in cap.err and "round 1: " in cap.err and "final: focus" in cap.err
    # every rolled-out candidate is a ledger proposal with the gate's decision
    props = Ledger(tmp_path / "run/ledger.sqlite").proposals()
    assert len(props) == report["budget"]["attempted"] >= 1
    assert sum(p["decision"] == "kept" for p in props) == report["budget"]["accepted"]
    assert {p["decision"] for p in props} <= {"kept", "verifier_rejected", "apply_failed"}
    assert load_kb(out) == load_kb(tmp_path / "run/kb/active.kb")


def test_pool_gate_on_request_takes_the_same_decisions(tmp_path, capsys):
    faulty = swapped(tmp_path)
    runs = {}
    for gate in ("local", "pool"):
        code = _repair(tmp_path, faulty, "--gate", gate, "--rounds", "2", run=gate)
        report = json.loads(capsys.readouterr().out)
        assert report["gate"] == gate
        props = Ledger(tmp_path / gate / "ledger.sqlite").proposals()
        runs[gate] = (code, report["final_focus"], [(p["diff"]["op"], p["diff"]["key"], p["decision"]) for p in props])
    assert runs["local"] == runs["pool"]


@pytest.mark.parametrize("extra, message", [
    (["--rounds", "0"], "--rounds must be positive"),
    (["--budget-episodes", "0"], "--budget-episodes must be positive"),
    (["--max-accepted", "0"], "--max-accepted must be positive"),
    (["--gate", "local", "--backend", "ray"], "--gate local"),
])
def test_bad_options_are_usage_errors(tmp_path, capsys, extra, message):
    code = main(["repair", str(KITCHEN), "--domain", "kitchen", "--focus", FOCUS, "--protect", PROTECT, "--run-dir", str(tmp_path / "r"), *extra])
    assert code == 64
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()  # nothing written


def test_a_missing_kb_is_an_error_before_anything_runs(tmp_path, capsys):
    code = main(["repair", str(tmp_path / "nope.kb"), "--domain", "kitchen", "--focus", FOCUS, "--protect", PROTECT, "--run-dir", str(tmp_path / "r")])
    assert code not in (0, 1)
    assert "nope.kb" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
