"""Command-line behaviour and exit codes."""

import json
from pathlib import Path

from kintsugi.cli import main

ROOT = Path(__file__).resolve().parents[1]
KB = str(ROOT / "kb/examples/kitchen.kb")


def test_check_ok(capsys):
    assert main(["check", KB]) == 0
    assert "ok: kitchen" in capsys.readouterr().out


def test_check_reports_kb_errors_with_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.kb"
    bad.write_text("raw r(int).\nrule R priority 1 when q(X) do go(X).\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.kb:2:" in err and "undefined predicate q/1" in err and "^" in err
    assert main(["check", str(bad), "--format", "json"]) == 2
    data = json.loads(capsys.readouterr().out)
    assert not data["ok"] and {d["code"] for d in data["diagnostics"]} >= {"undefined-predicate", "unresolved-action"}


def test_usage_error_is_64(capsys):
    try:
        main(["solve"])
    except SystemExit as e:
        assert e.code == 64


def test_fmt_check_and_write(tmp_path, capsys):
    p = tmp_path / "a.kb"
    p.write_text("raw   r(int) .\n")
    assert main(["fmt", "--check", str(p)]) == 1
    assert main(["fmt", "--write", str(p)]) == 0
    assert p.read_text() == "raw r(int).\n"
    assert main(["fmt", "--check", str(p)]) == 0


def test_compile_is_annotated(capsys):
    assert main(["compile", KB]) == 0
    out = capsys.readouterr().out
    assert "% L4.rule.DepositAtGoal" in out and "kitchen.kb:" in out and "k_fires(" in out


def test_solve_json_and_no_action_exit(tmp_path, capsys):
    assert main(["solve", KB, "--state", str(ROOT / "kb/examples/states/start.json"), "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "action" and data["trace"]["key"] == data["rule_key"]
    empty = tmp_path / "empty.json"
    empty.write_text('{"facts": []}')
    assert main(["solve", KB, "--state", str(empty)]) == 1
    assert "no action" in capsys.readouterr().out


def test_bad_state_exit_3(tmp_path, capsys):
    s = tmp_path / "s.json"
    s.write_text('{"facts": [["nope"]]}')
    assert main(["solve", KB, "--state", str(s)]) == 3
    assert "not a declared S0 raw fact" in capsys.readouterr().err


def test_unknown_domain_exit_5(capsys):
    assert main(["run", "--domain", "nowhere", "--bank", "x"]) == 5
    assert "unknown domain" in capsys.readouterr().err


def test_run_kitchen_json(tmp_path, capsys):
    code = main(["run", "--domain", "kitchen", "--bank", "smoke", "--workers", "1", "--no-progress", "--json", "-", "--out", str(tmp_path / "out")])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["total"] == 6 and data["zero_llm_calls"] is True
    assert set(data) >= {"solved", "total", "success_rate", "mean_steps", "per_family"}
    assert (tmp_path / "out" / "episodes.jsonl").exists()


def test_run_with_a_baseline_reports_three_ratios(tmp_path, capsys):
    """`--baseline` runs the peer policy on the same episodes and compares the two three
    ways: whole phases, each episode's own clock, and CPU per episode."""
    code = main(["run", "--domain", "textcraft", "--bank", "seed:0-5", "--baseline", "all", "--workers", "1", "--no-progress", "--json", "-", "--out", str(tmp_path / "out")])
    assert code == 0
    out = capsys.readouterr()
    data = json.loads(out.out)
    base = data["baselines"]["recursive_crafter"]
    assert base["total"] == data["total"] == 6
    ratios = base["kb_over_baseline"]
    assert set(ratios) == {"phase_wall", "episode_wall", "episode_cpu"}
    assert all(v > 0 for v in ratios.values())
    assert "KB/baseline: wall of the two phases" in out.err and "CPU per episode" in out.err
