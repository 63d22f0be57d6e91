"""Faults with real processes and real signals: a simulator that raises, a worker killed
with SIGKILL mid-episode (retried once, then errored), a simulator that hangs (killed at
the episode budget), and an interrupted run resumed from its episodes.jsonl."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from kintsugi.backends import BackendConfig, RunStats
from kintsugi.budgets import Budgets
from kintsugi.domain import Domain, EpisodeSpec, Observation, StepResult
from kintsugi.runner import run_bank, summarize

from kb_copies import one_place_kb, register_stub_domain

FAULTY_KB = one_place_kb("faulty")


class FaultyEnv:
    """Solved on the second step unless its episode says otherwise (``mode``)."""

    def __init__(self, spec: EpisodeSpec):
        self.mode = spec.params.get("mode", "ok")
        self.delay = float(spec.params.get("delay", 0))
        self.steps = 0

    def reset(self) -> Observation:
        return Observation((("at", "a"),))

    def execute(self, calls) -> StepResult:
        self.steps += 1
        if self.mode == "raise":
            raise RuntimeError("simulated sensor failure")
        if self.mode == "hang":
            time.sleep(3600)
        if self.delay:
            time.sleep(self.delay)
        won = self.steps >= 2
        return StepResult(Observation((("at", "a"),)), float(won), won, won)

    def close(self) -> None:
        pass


class FaultyDomain(Domain):
    name = "faulty"

    def banks(self):
        return {"mixed": "one episode per fault"}

    def episodes(self, bank, **options):
        modes = [("ok", 0), ("raise", 0), ("slow", 1.0), ("ok", 0), ("hang", 0)]
        return [EpisodeSpec("faulty", bank, f"e{i}-{m}", 10, m, params={"mode": m, "delay": d}) for i, (m, d) in enumerate(modes)]

    def make_env(self, spec):
        return FaultyEnv(spec)


@pytest.fixture
def faulty(tmp_path, monkeypatch):
    """The faulty domain, registered in this process (forked workers inherit it)."""
    register_stub_domain(monkeypatch, "faulty", FaultyDomain)
    kb = tmp_path / "faulty.kb"
    kb.write_text(FAULTY_KB, encoding="utf-8")
    return str(kb)


def _specs(*modes):
    return [s for s in FaultyDomain().episodes("mixed") if s.family in modes]


def test_simulator_exception_fails_the_episode_not_the_run(faulty):
    specs = _specs("ok", "raise")
    recs = run_bank("faulty", specs, faulty, backend=BackendConfig(workers=2), progress=False)
    by = {r.episode_id: r for r in recs}
    bad = by["e1-raise"]
    assert not bad.success and bad.error_kind == "simulator"
    assert bad.error.startswith("RuntimeError: simulated sensor failure") and "test_faults.py" in bad.error
    assert all(r.success for r in recs if r.family == "ok")
    s = summarize(recs)
    assert (s["solved"], s["errored"], s["total"]) == (2, 1, 3)


def _killer(kill_attempts: int):
    """on_start hook: SIGKILL the worker 0.3 s into the slow episode, on its first ``kill_attempts`` starts."""
    seen: dict[str, int] = {}

    def on_start(spec, pid):
        if spec.family != "slow":
            return
        seen[spec.episode_id] = seen.get(spec.episode_id, 0) + 1
        if seen[spec.episode_id] <= kill_attempts:
            threading.Timer(0.3, os.kill, (pid, signal.SIGKILL)).start()

    return on_start, seen


@pytest.mark.parametrize("workers", [1, 2])
def test_sigkilled_worker_is_retried_once_then_recorded_as_errored(faulty, workers):
    from kintsugi.backends import run_specs

    specs = _specs("ok", "slow")
    on_start, seen = _killer(kill_attempts=2)
    stats = RunStats("local", workers)
    recs = run_specs(BackendConfig(workers=workers), "faulty", specs, faulty, on_start=on_start, stats=stats)
    assert [r.episode_id for r in recs] == [s.episode_id for s in specs]
    slow = next(r for r in recs if r.family == "slow")
    assert seen[slow.episode_id] == 2  # first run and one retry
    assert slow.error_kind == "crashed" and "SIGKILL" in slow.error and "2 attempt" in slow.error
    assert all(r.success for r in recs if r.family == "ok")
    assert (stats.retried, stats.crashed) == (1, 1)
    assert summarize(recs)["errored"] == 1


def test_a_worker_killed_once_gets_its_episode_back(faulty):
    from kintsugi.backends import run_specs

    specs = _specs("ok", "slow")
    on_start, seen = _killer(kill_attempts=1)
    stats = RunStats("local", 2)
    recs = run_specs(BackendConfig(workers=2), "faulty", specs, faulty, on_start=on_start, stats=stats)
    assert all(r.success and r.error is None for r in recs)
    assert seen["e2-slow"] == 2 and (stats.retried, stats.crashed) == (1, 0)


def test_hanging_simulator_is_killed_at_the_episode_budget(faulty):
    specs = _specs("ok", "hang")
    budgets = Budgets(episode_s=0.5, kill_grace_s=0.5)
    t0 = time.monotonic()
    recs = run_bank("faulty", specs, faulty, backend=BackendConfig(workers=2, budgets=budgets), progress=False)
    assert time.monotonic() - t0 < 30
    hang = next(r for r in recs if r.family == "hang")
    assert hang.error_kind == "budget" and "episode wall budget exceeded" in hang.error and "killed" in hang.error
    assert all(r.success for r in recs if r.family == "ok")


def test_episode_budget_is_checked_between_steps(faulty):
    specs = _specs("slow")
    recs = run_bank("faulty", specs, faulty, backend=BackendConfig(workers=1, budgets=Budgets(episode_s=0.5)), progress=False)
    assert recs[0].error_kind == "budget" and recs[0].error.startswith("BudgetError: episode wall budget exceeded")
    assert recs[0].steps == 1


def _strip(path):
    out = []
    for line in open(path, encoding="utf-8"):
        d = json.loads(line)
        for k in ("wall_s", "engine_s", "env_s"):
            d.pop(k)
        out.append(d)
    return out


def _children(pid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = open(f"/proc/{d}/stat").read()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d))
    return out


def _alive(pid: int) -> bool:
    try:
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_resume_finishes_an_interrupted_run(tmp_path, root):
    """A real run SIGKILLed mid-bank, resumed, equals an uninterrupted one."""
    env = dict(os.environ, LITELLM_LOCAL_MODEL_COST_MAP="True")
    base = [sys.executable, "-m", "kintsugi.cli", "run", "--domain", "kitchen", "--bank", "dev", "--workers", "1", "--no-progress", "--save-traces", "all"]
    full, cut = tmp_path / "full", tmp_path / "cut"
    subprocess.run(base + ["--out", str(full)], check=True, env=env, cwd=root, capture_output=True)
    proc = subprocess.Popen(base + ["--out", str(cut)], env=env, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    episodes = cut / "episodes.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if episodes.exists() and sum(1 for _ in open(episodes, encoding="utf-8")) >= 3:
            break
        time.sleep(0.005)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert workers and not any(_alive(w) for w in workers), "the killed run's workers outlived it"
    n_cut = sum(1 for _ in open(episodes, encoding="utf-8"))
    assert not (cut / "summary.json").exists() and 3 <= n_cut < 60, "the run was not interrupted mid-bank"
    r = subprocess.run([sys.executable, "-m", "kintsugi.cli", "run", "--resume", str(cut), "--no-progress", "--workers", "1"], env=env, cwd=root, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "already recorded" in r.stderr
    assert _strip(cut / "episodes.jsonl") == _strip(full / "episodes.jsonl")
    assert (cut / "traces.jsonl").read_text() == (full / "traces.jsonl").read_text()
    a, b = (json.loads((d / "summary.json").read_text()) for d in (full, cut))
    for k in ("solved", "total", "errored", "per_family", "mean_steps", "kb_sha"):
        assert a[k] == b[k]
    assert b["resumed_episodes"] == n_cut or b["resumed_episodes"] == n_cut - 1  # a torn last line is run again
    assert not (cut / "steps.partial.jsonl").exists()


def test_resume_refuses_a_changed_kb(tmp_path, root):
    from kintsugi.cli import main
    from kintsugi.errors import EXIT_DOMAIN_ERROR

    kb = tmp_path / "k.kb"
    kb.write_text((root / "kb/examples/kitchen.kb").read_text().replace('include "', f'include "{root}/kb/examples/'), encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", "--domain", "kitchen", "--bank", "smoke", "--kb", str(kb), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    kb.write_text(kb.read_text().replace("priority 95", "priority 96"), encoding="utf-8")
    assert main(["run", "--resume", str(out), "--no-progress"]) == EXIT_DOMAIN_ERROR
