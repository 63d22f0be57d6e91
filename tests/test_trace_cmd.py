"""`kintsugi trace`, `run --save-traces`, and saved states that record the decision."""

import json
from pathlib import Path

import pytest

from kintsugi.cli import main
from kintsugi.engine import Engine, load_state

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A real kitchen run with a deliberately broken KB (no OpenHere rule): most episodes fail."""
    tmp = tmp_path_factory.mktemp("trace")
    text = (ROOT / "kb" / "examples" / "kitchen.kb").read_text()
    text = "\n".join(l for l in text.splitlines() if not l.startswith("rule OpenHere"))
    text = text.replace("protect DepositAtGoal, GrabTarget", "protect DepositAtGoal")
    text = text.replace('include "kitchen_scaffold.kb"', f'include "{ROOT / "kb" / "examples" / "kitchen_scaffold.kb"}"')
    kb = tmp / "broken.kb"
    kb.write_text(text)
    out, states = tmp / "run", tmp / "states"
    rc = main(["run", "--domain", "kitchen", "--bank", "smoke", "--kb", str(kb), "--workers", "1", "--no-progress", "--out", str(out), "--save-traces", "all", "--save-states", str(states)])
    assert rc == 0
    return out, states, kb


def _lines(path):
    return [json.loads(l) for l in path.read_text().splitlines() if l.strip()]


def test_save_traces_all_keeps_every_episode(run_dir):
    out, _, _ = run_dir
    failed = _lines(out / "failed_traces.jsonl")
    every = _lines(out / "traces.jsonl")
    assert len(every) == 6 and 0 < len(failed) < 6
    solved = [r for r in every if r["success"]]
    assert solved and all(r["steps"] and r["steps"][0].get("trace") for r in solved)
    assert {r["episode_id"] for r in failed} == {r["episode_id"] for r in every if not r["success"]}


def test_saved_states_record_the_decision_and_replay(run_dir):
    out, states, kb = run_dir
    engine = Engine.from_file(kb)
    trace = {r["episode_id"]: r for r in _lines(out / "traces.jsonl")}
    checked = 0
    for folder in sorted(states.iterdir())[:3]:
        steps = trace[folder.name]["steps"]
        for f in sorted(folder.glob("step_*.json"))[:4]:
            data = json.loads(f.read_text())
            step = int(f.stem.split("_")[1])
            assert data["decision"]["action"] == steps[step].get("action")
            assert data["decision"]["rule_key"] == steps[step].get("rule")
            d = engine.decide(load_state(f))  # the decision key is ignored when reading
            assert d.action == data["decision"]["action"]
            checked += 1
    assert checked >= 6


def test_trace_lists_and_shows_within_80_columns(run_dir, capsys):
    out, _, _ = run_dir
    assert main(["trace", str(out)]) == 0
    listing = capsys.readouterr().out
    assert "traced episode(s)" in listing and "kitchen-1" in listing
    assert main(["trace", str(out), "kitchen-1"]) == 0
    text = capsys.readouterr().out
    assert "FAILED" in text and "why not, at step" in text
    assert "SearchPrior" in text and "> You arrive at" in text
    assert main(["trace", str(out), "kitchen-1", "--step", "2"]) == 0
    step = capsys.readouterr().out
    assert "proof:" in step and "[L4.rule." in step
    for t in (listing, text, step):
        too_wide = [l for l in t.splitlines() if len(l) > 80]
        assert not too_wide, too_wide[:3]


def test_trace_picks_by_number_and_part_and_reports_unknown(run_dir, capsys):
    out, _, _ = run_dir
    assert main(["trace", str(out / "failed_traces.jsonl"), "1"]) == 0
    first = capsys.readouterr().out
    assert first.startswith("episode kitchen-")
    assert main(["trace", str(out), "nope"]) == 5
    assert "no traced episode" in capsys.readouterr().err
    assert main(["trace", str(out.parent / "missing")]) == 5


@pytest.mark.slow
def test_trace_of_a_metaworld_heldout_failure_fits_80_columns(tmp_path, capsys, monkeypatch):
    """disassemble-v3, held-out seed 10001: the KB fails it (benchmarks/RESULTS.md); its trace
    must read in an 80-column terminal. About 30 s."""
    pytest.importorskip("metaworld")
    monkeypatch.setenv("MUJOCO_GL", "egl")
    out = tmp_path / "run"
    assert main(["run", "--domain", "metaworld", "--bank", "disassemble-v3", "--split", "heldout", "--episodes", "2", "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    capsys.readouterr()
    failed = _lines(out / "failed_traces.jsonl")
    assert [r["episode_id"] for r in failed] == ["disassemble-v3/heldout/10001"]
    assert main(["trace", str(out), "10001"]) == 0
    text = capsys.readouterr().out
    assert "FAILED, 500 step(s)" in text and "why not, at step 499" in text and "repeated to step" in text
    assert max(len(l) for l in text.splitlines()) <= 80
    assert main(["trace", str(out), "10001", "--step", "45"]) == 0
    step = capsys.readouterr().out
    assert "proof:" in step and max(len(l) for l in step.splitlines()) <= 80
