"""--engine / $KINTSUGI_ENGINE pick the decision path; both give the same decision."""

from __future__ import annotations

import os

import pytest

from kintsugi.cli import main
from kintsugi.engine import ENGINE_ENV, Engine
from kintsugi.errors import EngineError

KB = "kb/examples/kitchen.kb"
STATE = "kb/examples/states/deposit.json"


def test_env_var_picks_the_path(monkeypatch):
    monkeypatch.setenv(ENGINE_ENV, "clingo")
    assert Engine.from_file(KB).fast is None
    monkeypatch.setenv(ENGINE_ENV, "fast")
    assert Engine.from_file(KB).fast is not None
    monkeypatch.setenv(ENGINE_ENV, "gringo")
    with pytest.raises(EngineError, match="choose one of fast, clingo"):
        Engine.from_file(KB)


def test_solve_is_byte_identical_on_both_paths_and_the_flag_does_not_leak(capsys):
    before = os.environ.get(ENGINE_ENV)
    outputs = {}
    for path in ("fast", "clingo"):
        assert main(["solve", KB, "--state", STATE, "--format", "json", "--engine", path]) == 0
        outputs[path] = capsys.readouterr().out
        assert os.environ.get(ENGINE_ENV) == before
    assert outputs["fast"] == outputs["clingo"]


def test_run_on_the_clingo_path_gives_the_same_records(tmp_path, capsys):
    import json

    summaries = {}
    for path in ("fast", "clingo"):
        out = tmp_path / path
        assert main(["run", "--domain", "kitchen", "--bank", "smoke", "--workers", "1", "--no-progress", "--engine", path,
                     "--out", str(out), "--json", "-"]) == 0
        s = json.loads(capsys.readouterr().out)
        summaries[path] = (s["solved"], s["total"], s["mean_steps"])
    assert summaries["fast"] == summaries["clingo"]
