"""Both arms of `kintsugi run --baseline` on the same local pool: the peer baseline runs in
worker processes scheduled, recycled and clocked like the KB policy's; the domain's
``preload()`` runs once, in the parent, and every worker of either arm inherits it;
workers are replaced by memory (``recycle_mb``) or count (``recycle``), by the same rule."""

from __future__ import annotations

import os
import sys

import pytest

from kintsugi.backends import BackendConfig, RunStats, _Scheduler, run_baseline_specs, run_specs
from kintsugi.domain import Domain, EpisodeSpec, Observation, StepResult
from kintsugi.errors import DomainError, KintsugiError

from kb_copies import one_place_kb, register_stub_domain

KB = one_place_kb("twoarm")

#: set by preload() in the process that calls it (forked workers inherit the value)
PRELOADED = {"pid": None, "calls": 0}


class _Env:
    def __init__(self, spec):
        self.steps = 0

    def reset(self):
        return Observation((("at", "a"),))

    def execute(self, calls):
        self.steps += 1
        won = self.steps >= 2
        return StepResult(Observation((("at", "a"),)), float(won), won, won, False, f"preloaded by {PRELOADED['pid']}")

    def close(self):
        pass


def _peer(spec):
    return {"episode_id": spec.episode_id, "family": spec.family, "success": spec.family != "lose", "steps": 2,
            "pid": os.getpid(), "preloaded_by": PRELOADED["pid"]}


class TwoArmDomain(Domain):
    name = "twoarm"

    def banks(self):
        return {"b": "six episodes, two families"}

    def episodes(self, bank, **options):
        return [EpisodeSpec("twoarm", bank, f"{fam}{i}", 10, fam) for fam in ("win", "lose") for i in range(3)]

    def make_env(self, spec):
        return _Env(spec)

    def preload(self):
        PRELOADED["pid"] = os.getpid()
        PRELOADED["calls"] += 1

    def baselines(self):
        return {"peer": _peer}


@pytest.fixture
def twoarm(tmp_path, monkeypatch):
    register_stub_domain(monkeypatch, "twoarm", TwoArmDomain)
    monkeypatch.setitem(PRELOADED, "pid", None)
    monkeypatch.setitem(PRELOADED, "calls", 0)
    kb = tmp_path / "twoarm.kb"
    kb.write_text(KB, encoding="utf-8")
    return str(kb)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers inherit the parent's preload by fork")
def test_baseline_runs_on_the_pool_in_bank_order_with_cpu_and_inherited_preload(twoarm):
    specs = TwoArmDomain().episodes("b")
    stats = RunStats("local", 2)
    seen = []
    recs = run_baseline_specs(BackendConfig(workers=2), "twoarm", "peer", specs, on_record=seen.append, stats=stats)
    assert [r["episode_id"] for r in recs] == [s.episode_id for s in specs]
    assert [r["success"] for r in recs] == [True] * 3 + [False] * 3 and len(seen) == 6
    assert all(r["cpu_s"] >= 0 and r["wall_s"] > 0 for r in recs)
    assert {r["pid"] for r in recs} <= set(stats.worker_pids) and os.getpid() not in {r["pid"] for r in recs}
    assert {r["preloaded_by"] for r in recs} == {os.getpid()} and PRELOADED["calls"] == 1
    assert stats.episodes == 6 and stats.episode_s > 0
    with pytest.raises(DomainError):
        run_baseline_specs(BackendConfig(workers=1), "twoarm", "nosuch", specs)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers inherit the parent's preload by fork")
def test_both_arms_recycle_by_the_same_rule_and_inherit_the_preload(twoarm):
    specs = TwoArmDomain().episodes("b")
    cfg = BackendConfig(workers=1, recycle=2)
    kb_stats, peer_stats = RunStats("local", 1), RunStats("local", 1)
    kb_recs = run_specs(cfg, "twoarm", specs, twoarm, stats=kb_stats)
    peer = run_baseline_specs(cfg, "twoarm", "peer", specs, stats=peer_stats)
    assert all(r.success for r in kb_recs)
    # six episodes, a new worker every two: three processes on each arm
    assert len(kb_stats.worker_pids) == len(peer_stats.worker_pids) == 3
    assert len({r["pid"] for r in peer}) == 3
    assert {r["preloaded_by"] for r in peer} == {os.getpid()} and PRELOADED["calls"] == 2  # once per arm, in the parent


def test_recycle_rule():
    specs = TwoArmDomain().episodes("b")

    def sched(**kw):
        s = _Scheduler(BackendConfig(**kw), specs, None, None, RunStats("local", 1))
        return s

    mb = 2**20
    by_memory = sched()  # default: by resident memory only
    assert BackendConfig().recycle is None and BackendConfig().recycle_mb == 2048
    assert not by_memory.recycle(10_000, 100 * mb) and by_memory.recycle(1, 2049 * mb)
    by_count = sched(recycle=3, recycle_mb=None)
    assert not by_count.recycle(2, 10**12) and by_count.recycle(3, 0)
    done = sched(recycle=1)
    done.queue.clear()
    assert not done.recycle(5, 10**12)  # nothing left to run: no new worker
    for bad in ({"recycle": 0}, {"recycle_mb": 0}, {"retries": -1}):
        with pytest.raises(KintsugiError):
            BackendConfig(**bad)


@pytest.mark.parametrize("domain", ["kitchen", "textcraft", "alfworld", "metaworld"])
def test_clause_functions_written_before_forking_decide_alike(domain):
    """``FastPath.prepare()`` (what the pool's parent runs before forking) writes every
    clause function up front: the recorded states decide as with functions written on first use."""
    from test_fastpath_soundness import recorded

    from kintsugi.engine import Engine

    kb, states = recorded(domain)
    lazy = Engine.from_file(kb, cache_size=0)
    eager = Engine.from_file(kb, cache_size=0)
    assert eager.fast.prepare() > 0 and eager.fast.prepare() == 0
    for i, s in enumerate(states):
        a, b = lazy.decide(s, trace=i % 2 == 0), eager.decide(s, trace=i % 2 == 0)
        assert a.to_dict() == b.to_dict() and a.fields == b.fields, f"{domain} state {i}"
    assert eager.stats["fast"] == lazy.stats["fast"] == len(states)


def test_run_writes_the_baseline_records(tmp_path, capsys):
    import json

    from kintsugi.cli import main

    out = tmp_path / "out"
    assert main(["run", "--domain", "textcraft", "--bank", "seed:0-3", "--baseline", "all", "--workers", "2", "--no-progress", "--json", "-", "--out", str(out)]) == 0
    base = json.loads(capsys.readouterr().out)["baselines"]["recursive_crafter"]
    rows = [json.loads(l) for l in (out / base["records"]).read_text().splitlines()]
    assert [r["episode_id"] for r in rows] == [json.loads(l)["episode_id"] for l in (out / "episodes.jsonl").read_text().splitlines()]
    assert all(r["cpu_s"] >= 0 and r["wall_s"] > 0 for r in rows) and sum(r["success"] for r in rows) == base["solved"]
    assert base["backend"]["episodes"] == 4 and base["backend"]["workers"] == 2


def test_a_reported_episode_logs_its_calls_rendered(twoarm):
    """Step entries keep the decision's skill calls and render them only for an episode that
    is reported (failed, or save_traces="all"): the log shows the same text as before."""
    from kintsugi.engine import Engine, State
    from kintsugi.runner import run_episode

    domain = TwoArmDomain()
    spec = domain.episodes("b")[0]
    engine = Engine.from_file(twoarm)
    rec = run_episode(engine, domain, spec, save_traces="all")
    want = [c.render() for c in engine.decide(State.of((("at", "a"),)), trace=False).calls]
    assert rec.success and len(rec.steps_log) == 2 and want
    assert all(s["calls"] == want and all(type(c) is str for c in s["calls"]) for s in rec.steps_log)
    assert run_episode(engine, domain, spec).steps_log == []  # a solved episode keeps no log


def test_state_of_returns_an_already_canonical_tuple_as_it_is():
    """MetaWorld's facts come in the order of a State, which State.of then keeps without
    sorting; any other order, a duplicate or a non-plain fact still goes through the sort."""
    import random

    from kintsugi.domains.metaworld import observation as O
    from kintsugi.engine import State

    rng = random.Random(3)
    for _ in range(50):
        facts = O.facts_of([rng.uniform(-1, 1) for _ in range(O.OBS_DIM)], "reach_v3")
        s = State.of(facts)
        assert s.facts is facts and s.facts == State.of(list(reversed(facts))).facts
    shuffled = (("p", 2), ("p", 1))
    assert State.of(shuffled).facts == (("p", 1), ("p", 2))
    assert State.of((("p", 1), ("p", 1))).facts == (("p", 1),)
    assert State.of((("p", 1), ("p", True))).facts == (("p", 1),)  # equal facts: the first is kept
    assert State.of((("p", True), ("p", 1))).facts == (("p", True),)


def test_state_of_a_tuple_matches_its_definition():
    """The already-canonical shortcut against the definition (tests/test_state_canonical.py),
    on tuples of random facts, sorted or not."""
    import random

    from test_state_canonical import reference

    from kintsugi.engine import State

    rng = random.Random(11)
    values = [0, 1, -3, "a", "b", "a\x00b", "", "10", True, ("f", 1), ["g", 2], "f"]
    for _ in range(3000):
        facts = [tuple([rng.choice(["p", "q"])] + [rng.choice(values) for _ in range(rng.randint(0, 2))]) for _ in range(rng.randint(0, 6))]
        if rng.random() < 0.5:
            facts = list(reference(facts, ()).facts)  # sorted and distinct
        want = reference(facts, facts[:2])
        got = State.of(tuple(facts), tuple(facts[:2]))
        assert got == want
        assert [[type(x) for x in f] for f in got.facts + got.prev] == [[type(x) for x in f] for f in want.facts + want.prev]
