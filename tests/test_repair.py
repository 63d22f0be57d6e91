"""`kintsugi repair`: a mutated kitchen KB repaired by the search editor within a small budget."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

from kintsugi.cli import main
from kintsugi.gate import load_kb
from kintsugi.ledger import Ledger
from kintsugi.syntax import format_kb
from kintsugi.verifier import Bank, Verifier

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT / "kb/examples/kitchen.kb"
FOCUS, PROTECT, HELDOUT = "seed:0-29", "seed:30-41", "seed:1000-1029"
BUDGET = 700


def drop_literal(tmp_path: Path) -> Path:
    """Fault: TransportToGoal loses its `ready(O)` literal (it then carries objects that are not ready)."""
    kb = load_kb(KITCHEN)
    ents = []
    for e in kb.entries:
        if e.key == "L4.rule.TransportToGoal":
            e = replace(e, guard=tuple(l for l in e.guard if "ready" not in l.dsl()))
        ents.append(e)
    path = tmp_path / "faulty.kb"
    path.write_text(format_kb(kb.replace_entries(tuple(ents))), encoding="utf-8")
    return path


def solved(kb, bank: str) -> int:
    v = Verifier("kitchen", Bank("kitchen", bank), Bank("kitchen", bank), allow_heldout=True)  # measuring, not tuning
    return v._evaluate(kb, v.focus)[0].solved


def test_repair_restores_a_mutated_kitchen_kb(tmp_path, capsys):
    faulty = drop_literal(tmp_path)
    before_text = faulty.read_text()
    good = load_kb(KITCHEN)
    target = solved(good, FOCUS)
    assert solved(load_kb(faulty), FOCUS) < target  # the fault matters on the focus bank
    out = tmp_path / "repaired.kb"
    code = main([
        "repair", str(faulty), "--domain", "kitchen", "--focus", FOCUS, "--protect", PROTECT, "--budget-episodes", str(BUDGET),
        "--rounds", "12", "--smoke", "1", "--workers", "1", "--run-dir", str(tmp_path / "run"), "-o", str(out),
    ])
    report = json.loads(capsys.readouterr().out)
    assert code == 0
    assert faulty.read_text() == before_text  # the input is never overwritten
    repaired = load_kb(out)
    assert report["final_focus"] == [target, 30]
    assert report["budget"]["eval_episodes"] <= BUDGET + 40  # the last proposal may overrun by one evaluation
    assert 1 <= report["budget"]["accepted"] <= 10
    # the repaired KB holds on a bank the editor never saw
    assert solved(repaired, HELDOUT) >= solved(good, HELDOUT)
    # every rolled-out candidate is in the ledger with the gate's decision
    props = Ledger(tmp_path / "run/ledger.sqlite").proposals()
    assert len(props) == report["budget"]["attempted"]
    assert {p["decision"] for p in props} <= {"kept", "verifier_rejected", "apply_failed"}
    assert all(p["diff"]["rationale"].startswith("search editor:") for p in props)


def test_repair_rejects_a_bad_budget(tmp_path, capsys):
    code = main(["repair", str(KITCHEN), "--domain", "kitchen", "--focus", FOCUS, "--protect", PROTECT, "--budget-episodes", "0", "--run-dir", str(tmp_path / "r")])
    assert code != 0
    assert "budget-episodes" in capsys.readouterr().err


@pytest.mark.parametrize("opts, says", [("foo=1", "threshold_demotion=kind|key"), ("threshold_demotion=x", "'kind' or 'key'"), ("seed=2", "--seed")])
def test_repair_rejects_bad_search_options_before_any_run(tmp_path, capsys, opts, says):
    code = main(["repair", str(KITCHEN), "--domain", "kitchen", "--focus", FOCUS, "--protect", PROTECT, "--search-options", opts, "--run-dir", str(tmp_path / "r")])
    assert code == 64 and says in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def _bench():
    import bench_modules

    return bench_modules.load("repair_bench_run", "benchmarks/repair/run.py")


def _with(kb, key, **changes):
    return kb.replace_entries(tuple(replace(e, **changes) if e.key == key else e for e in kb.entries))


def test_sound_exclusion_without_a_rollout(tmp_path):
    """A mutation that takes the unmutated KB's decision on every recorded focus state is
    excluded without a rollout (and its rollout would indeed be identical); one that changes a
    decision there is not excluded by the screen."""
    bench = _bench()
    good = load_kb(KITCHEN)
    focus = Bank("kitchen", "seed:0-9")
    traj = bench.record_focus(good, "kitchen", focus)
    screen = bench.DecisionScreen(good, traj)
    assert screen.n_states == sum(len(s) for _r, s in traj) > 0
    # the bad-command monitor without its `not is_open(R)` literal: it never triggers on these rollouts
    mon = good.get("L5.monitor.bad_command")
    quiet = _with(good, mon.key, trigger=tuple(l for l in mon.trigger if "is_open" not in l.dsl()))
    assert format_kb(quiet) != format_kb(good)
    assert screen.same_decisions(quiet) == (True, -1)
    # sound: rolled out anyway, every episode is the same (steps and success)
    v = Verifier("kitchen", focus, focus, smoke=0)
    a, b = v._evaluate(good, focus)[0], v._evaluate(quiet, focus)[0]
    assert (a.solved, a.mean_steps, a.failed_ids) == (b.solved, b.mean_steps, b.failed_ids)
    # DepositAtGoal below GoToTarget: it changes decisions, so it is rolled out
    swapped = _with(good, "L4.rule.DepositAtGoal", priority=45)
    same, where = screen.same_decisions(swapped)
    assert not same and where >= 0
    assert v._evaluate(swapped, focus)[0].solved < a.solved


def test_local_verifier_decides_like_the_gate():
    """The in-process verifier with early stopping accepts and rejects as the pool-backed
    verifier does; a rejected-early candidate ran fewer episodes and says so."""
    from kintsugi.harness.search.rollout import LocalVerifier

    good = load_kb(KITCHEN)
    bad = _with(good, "L4.rule.DepositAtGoal", priority=45)
    worse = _with(bad, "L4.rule.TransportToGoal", priority=1)
    focus, protect = Bank("kitchen", "seed:0-9"), Bank("kitchen", "seed:10-15")
    ref = Verifier("kitchen", focus, protect, smoke=1)
    loc = LocalVerifier("kitchen", focus, protect, smoke=1)
    for base, cand in ((bad, good), (bad, worse), (good, bad)):
        r, l = ref.verify(base, cand), loc.verify(base, cand)
        assert (r.accepted, r.reason) == (l.accepted, l.reason)
        if l.accepted:
            assert (l.focus_after.solved, l.protect_after.solved) == (r.focus_after.solved, r.protect_after.solved)
    assert loc.stopped_early and all(n < total for _b, n, total in loc.stopped_early)


def test_a_candidate_stopped_early_is_not_shown_as_measured(tmp_path):
    """The in-process gate stops a worse candidate's focus rollout early: the round's line
    names the episodes it ran and the bound, not the partial count over the whole bank, and
    rounds.jsonl and the ledger record the same partial measurement."""
    import io
    import re

    from kintsugi.harness.editors import ReplayEditor
    from kintsugi.harness.loop import evolve
    from kintsugi.harness.search.rollout import LocalVerifier

    bad = _with(load_kb(KITCHEN), "L4.rule.DepositAtGoal", priority=45)
    start = tmp_path / "bad.kb"
    start.write_text(format_kb(bad), encoding="utf-8")
    worse = {"op": "modify_priority", "layer": "L4", "key": "L4.rule.TransportToGoal", "path": "priority", "payload": {"priority": 1}}
    (tmp_path / "p.jsonl").write_text(json.dumps(worse) + "\n", encoding="utf-8")
    focus, protect = Bank("kitchen", "seed:0-9"), Bank("kitchen", "seed:10-15")
    v = LocalVerifier("kitchen", focus, protect, smoke=1)
    out = io.StringIO()
    evolve("kitchen", start, ReplayEditor(tmp_path / "p.jsonl"), focus=focus.name, protect=protect.name, run_dir=tmp_path / "run",
           rounds=1, smoke=1, banks=(focus, protect), verifier=v, out=out)
    assert v.stopped_early and v.stopped_early[0][0] == focus.name
    _bank, ran, total = v.stopped_early[0]
    assert ran < total == 10
    line = next(l for l in out.getvalue().splitlines() if l.startswith("round 1:"))
    m = re.search(r"focus (\d+)/10 -> stopped after (\d+) of 10 episodes \((\d+) solved\): cannot exceed (\d+)/10$", line)
    assert m, line
    before, solved = int(m[1]), int(m[3])
    assert int(m[2]) == ran and int(m[4]) == before and solved + (total - ran) <= before
    assert f"-> {solved}/10" not in line
    row = json.loads((tmp_path / "run/rounds.jsonl").read_text().splitlines()[0])
    assert row["reason"] == "focused_failed" and row["stopped_early"] is True
    assert (row["focus_before"], row["focus_after"], row["focus_episodes"], row["total"]) == (before, solved, ran, 10)
    (p,) = Ledger(tmp_path / "run/ledger.sqlite").proposals()
    assert p["decision"] == "verifier_rejected" and p["metrics_after"]["focus"]["total"] == ran
    assert p["metrics_after"]["focus"]["solved"] == solved and f"stopped after {ran} of 10 episodes" in p["message"]


def _rotating_run(tmp_path, rotate: bool):
    """Fault: GoToProcessTool deleted. Its focus bank (seeds 0-9) never needs it; the protect
    bank (10-19) does, in one episode (kitchen-14)."""
    import io

    from kintsugi.harness.loop import evolve
    from kintsugi.harness.search.editor import SearchEditor
    from kintsugi.harness.search.rollout import LocalVerifier

    good = load_kb(KITCHEN)
    faulty = good.replace_entries(tuple(e for e in good.entries if e.key != "L4.rule.GoToProcessTool"))
    start = tmp_path / f"faulty{rotate}.kb"
    start.write_text(format_kb(faulty), encoding="utf-8")
    focus, protect = Bank("kitchen", "seed:0-9"), Bank("kitchen", "seed:10-19")
    v = LocalVerifier("kitchen", focus, protect, smoke=0)
    out = io.StringIO()
    res = evolve("kitchen", start, SearchEditor(0, max_sites=8, kind_screen=8, max_screen=200, per_rule=1), focus=focus.name, protect=protect.name,
                 run_dir=tmp_path / f"run{rotate}", rounds=8, smoke=0, banks=(focus, protect), verifier=v, out=out, rotate=rotate, budget_episodes=200)
    return v, res, out.getvalue(), faulty, focus, protect


def test_rotate_makes_the_protect_banks_failures_the_focus(tmp_path):
    """With ``rotate``, a fault only the protect bank shows is repaired: the banks swap roles
    (the focus has no failure left), the edit is gated on the protect bank, and the verifier
    ends with its own roles. Without it the editor has nothing to work on."""
    v0, res0, log0, faulty, focus, protect = _rotating_run(tmp_path, False)
    assert v0._evaluate(faulty, focus)[0].solved == 10 and v0._evaluate(faulty, protect)[0].solved == 9
    assert res0.budget["accepted"] == 0 and "no more proposals" in log0

    v, res, log, _faulty, focus, protect = _rotating_run(tmp_path, True)
    assert "the banks swap roles (the focus bank has no failure left): focus seed:10-19, protect seed:0-9" in log
    assert v.focus is focus and v.protect is protect  # the roles are given back
    final = load_kb(tmp_path / "runTrue/kb/active.kb")
    assert res.budget["accepted"] >= 1
    assert v._evaluate(final, protect)[0].solved == 10 and v._evaluate(final, focus)[0].solved == 10
    man = json.loads((tmp_path / "runTrue/manifest.json").read_text())
    assert man["rotations"][0]["focus"] == "seed:10-19"
    # the incumbent's measurement taken to decide the swap is counted
    assert res.budget["rotation_episodes"] >= 10
    props = Ledger(tmp_path / "runTrue/ledger.sqlite").proposals()
    assert res.budget["eval_episodes"] == sum(p["eval_episodes"] or 0 for p in props) + res.budget["rotation_episodes"]


def _two_failing_banks(tmp_path):
    """A kitchen KB that fails on both banks, two copies of a proposal the gate rejects, and a
    local verifier: (bad KB, its path, the proposals file, focus, protect, verifier)."""
    from kintsugi.harness.search.rollout import LocalVerifier

    bad = _with(load_kb(KITCHEN), "L4.rule.DepositAtGoal", priority=45)
    start = tmp_path / "bad.kb"
    start.write_text(format_kb(bad), encoding="utf-8")
    worse = {"op": "modify_priority", "layer": "L4", "key": "L4.rule.TransportToGoal", "path": "priority", "payload": {"priority": 1}}
    (tmp_path / "p.jsonl").write_text((json.dumps(worse) + "\n") * 2, encoding="utf-8")
    focus, protect = Bank("kitchen", "seed:0-9"), Bank("kitchen", "seed:10-15")
    v = LocalVerifier("kitchen", focus, protect, smoke=0)
    return bad, start, tmp_path / "p.jsonl", focus, protect, v


def test_rotate_after_swaps_on_a_run_of_rejections(tmp_path):
    """``rotate_after=1``: after one rejected proposal the banks swap (both have failures)."""
    import io

    from kintsugi.harness.editors import ReplayEditor
    from kintsugi.harness.loop import evolve

    bad, start, proposals, focus, protect, v = _two_failing_banks(tmp_path)
    assert v._evaluate(bad, focus)[0].solved < 10 and v._evaluate(bad, protect)[0].solved < 6
    out = io.StringIO()
    evolve("kitchen", start, ReplayEditor(proposals), focus=focus.name, protect=protect.name, run_dir=tmp_path / "run",
           rounds=2, smoke=0, banks=(focus, protect), verifier=v, out=out, rotate=True, rotate_after=1)
    lines = out.getvalue().splitlines()
    assert "round 2: the banks swap roles (1 rejections in a row): focus seed:10-15, protect seed:0-9" in lines
    assert not any("swap" in l for l in lines if l.startswith("round 1:"))
    assert v.focus is focus  # given back at the end
    rows = [json.loads(l) for l in (tmp_path / "run/rounds.jsonl").read_text().splitlines()]
    assert [r["total"] for r in rows] == [10, 6]  # round 2 was gated on the protect bank as the focus


def test_rotate_gives_the_roles_back_when_a_round_raises(tmp_path):
    """A fault out of a round after a swap (here the editor's, not an EditorError) propagates,
    and the caller's verifier still ends with its own focus and protect banks."""
    import io

    from kintsugi.harness.editors import ReplayEditor
    from kintsugi.harness.loop import evolve

    class Breaks(ReplayEditor):
        def propose(self, rnd):
            if rnd.number == 2:
                raise RuntimeError("editor broke")
            return super().propose(rnd)

    bad, start, proposals, focus, protect, v = _two_failing_banks(tmp_path)
    out = io.StringIO()
    with pytest.raises(RuntimeError, match="editor broke"):
        evolve("kitchen", start, Breaks(proposals), focus=focus.name, protect=protect.name, run_dir=tmp_path / "run",
               rounds=2, smoke=0, banks=(focus, protect), verifier=v, out=out, rotate=True, rotate_after=1)
    assert "round 2: the banks swap roles" in out.getvalue()
    assert v.focus is focus and v.protect is protect
