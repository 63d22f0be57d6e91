"""The local process pool and Ray give the same per-episode records; Ray survives a
SIGKILLed actor the way the pool survives a killed process. One local Ray instance
(2 CPUs) is started for the whole module."""

from __future__ import annotations

import json
import os
import signal
import pytest

from kintsugi.backends import BACKENDS, BackendConfig, RunStats, add_backend_args, run_specs
from kintsugi.errors import KintsugiError
from kintsugi.registry import get_domain

TIMINGS = ("wall_s", "engine_s", "env_s")


def _strip(records):
    return [{k: v for k, v in (r.summary_dict() if hasattr(r, "summary_dict") else r).items() if k not in TIMINGS} for r in records]


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    os.environ.pop("RAY_ADDRESS", None)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield ray
    ray.shutdown()


def test_config_validation_and_cli_options():
    import argparse

    with pytest.raises(KintsugiError):
        BackendConfig("dask")
    with pytest.raises(KintsugiError):
        BackendConfig("local", workers=0)
    with pytest.raises(KintsugiError):
        BackendConfig("local", ray_address="ray://head:10001")
    p = argparse.ArgumentParser()
    p.add_argument("--workers", type=int, default=2)
    add_backend_args(p)
    cfg = BackendConfig.from_args(p.parse_args(["--backend", "ray", "--ray-address", "10.0.0.1:6379", "--grounding-budget", "0", "--episode-budget", "60"]))
    assert (cfg.name, cfg.workers, cfg.ray_address) == ("ray", 2, "10.0.0.1:6379")
    assert (cfg.budgets.grounding_s, cfg.budgets.grounding_mb, cfg.budgets.episode_s) == (None, 1024, 60)
    assert BACKENDS == ("local", "ray")


def test_cli_run_on_ray_matches_local(ray_local, tmp_path, capsys):
    from kintsugi.cli import main

    summaries = {}
    for name in BACKENDS:
        out = tmp_path / name
        assert main(["run", "--domain", "kitchen", "--bank", "dev", "--backend", name, "--workers", "2", "--no-progress", "--out", str(out), "--json", "-"]) == 0
        summaries[name] = json.loads(capsys.readouterr().out)
        summaries[name]["records"] = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines()]
    a, b = summaries["local"], summaries["ray"]
    assert _strip(a["records"]) == _strip(b["records"])
    for k in ("solved", "total", "errored", "per_family", "mean_steps", "kb_sha"):
        assert a[k] == b[k]
    for name, s in summaries.items():
        assert s["backend"]["backend"] == name and s["backend"]["episodes"] == s["total"] and s["backend"]["overhead_s"] >= 0
        assert s["backend"]["crashed"] == 0


def test_ray_actor_sigkilled_mid_episode_is_retried_once_then_errored(ray_local):
    domain = get_domain("kitchen")
    specs = domain.episodes("smoke")
    victim = specs[1].episode_id
    kills = []

    def on_start(spec, pid):
        if spec.episode_id == victim:
            kills.append(pid)
            os.kill(pid, signal.SIGKILL)

    stats = RunStats("ray", 2)
    recs = run_specs(BackendConfig("ray", 2), "kitchen", specs, domain.default_kb(), on_start=on_start, stats=stats)
    assert len(kills) == 2 and kills[0] != kills[1]  # the retry ran on a fresh actor
    bad = next(r for r in recs if r.episode_id == victim)
    assert bad.error_kind == "crashed" and "2 attempt" in bad.error
    assert all(r.success for r in recs if r.episode_id != victim)
    assert (stats.retried, stats.crashed) == (1, 1)


@pytest.mark.parametrize("command", ["run", "ablate", "verify", "gate", "evolve", "repair"])
def test_commands_that_run_banks_take_the_backend_options(command):
    from kintsugi.cli import build_parser

    p = build_parser()
    sub = next(a for a in p._actions if a.dest == "command")
    if command not in sub.choices:
        pytest.skip(f"no {command} command in this tree")
    opts = {a.dest for a in sub.choices[command]._actions}
    assert {"backend", "ray_address", "grounding_budget", "grounding_mb", "episode_budget", "workers"} <= opts


def test_scheduler_keeps_a_worker_on_its_family():
    """A free worker gets the next episode of the family it last ran, else one of a family no
    other worker is on, else the next: per-process set-up (a MetaWorld task's model) is paid
    once per family, not once per worker and family."""
    from kintsugi.backends import BackendConfig, RunStats, _Scheduler
    from kintsugi.domain import EpisodeSpec

    specs = [EpisodeSpec("d", "b", f"{fam}{i}", 10, fam) for fam in ("a", "b", "c") for i in range(3)]
    sched = _Scheduler(BackendConfig(), specs, None, None, RunStats("local", 2))
    first = sched.take()
    second = sched.take(None, frozenset({"a"}))
    assert (specs[first].episode_id, specs[second].episode_id) == ("a0", "b0")
    assert specs[sched.take("a", frozenset({"b"}))].episode_id == "a1"
    assert specs[sched.take("b", frozenset({"a"}))].episode_id == "b1"
    assert [specs[sched.take("a", frozenset({"b"}))].episode_id for _ in range(2)] == ["a2", "c0"]
    assert [specs[i].episode_id for i in sched.queue] == ["b2", "c1", "c2"]
    assert specs[sched.take()].episode_id == "b2"
