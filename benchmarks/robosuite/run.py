"""RoboSuite single-arm tasks: the KB policy beside the scripted policy, per task.

    python benchmarks/robosuite/run.py --bank single_arm --split heldout --episodes 5
    python benchmarks/robosuite/run.py --bank lift --split train --episodes 3 --no-scripted

One process (no pool, numba compiles once): every episode of the bank with the KB
(`kintsugi.runner.run_episode`, as `kintsugi run` does), then the same episodes (same
tasks, seeds, 500-step horizon, success = env._check_success() after any step) with the
scripted policy. Prints a Markdown table per task: success, mean steps of the solved
episodes, wall seconds per episode for both, the KB/scripted wall-time ratio and the
engine's share of the KB's time. Numbers go to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import OrderedDict
from pathlib import Path

from kintsugi.engine import Engine
from kintsugi.registry import get_domain
from kintsugi.runner import run_episode


def _row() -> dict:
    return {"n": 0, "ok": 0, "steps": 0, "wall": 0.0, "engine": 0.0}


def _add(rows: "OrderedDict[str, dict]", family: str, ok: bool, steps: int, wall: float, engine: float = 0.0) -> None:
    r = rows.setdefault(family, _row())
    r["n"] += 1
    r["ok"] += int(ok)
    r["steps"] += steps if ok else 0
    r["wall"] += wall
    r["engine"] += engine


def run(args) -> dict:
    domain = get_domain("robosuite")
    specs = domain.episodes(args.bank, split=args.split, episodes=args.episodes)
    kb = args.kb or domain.default_kb()
    engine = Engine.from_file(kb)
    kb_rows: "OrderedDict[str, dict]" = OrderedDict()
    sc_rows: "OrderedDict[str, dict]" = OrderedDict()
    failures: list[str] = []
    t0 = time.perf_counter()
    for spec in specs:
        rec = run_episode(engine, domain, spec, keep_log=False)
        _add(kb_rows, spec.family, rec.success, rec.steps, rec.wall_s, rec.engine_s)
        if not rec.success:
            failures.append(spec.episode_id + (f" ({rec.error})" if rec.error else ""))
        if args.progress:
            print(f"kb {spec.episode_id}: {'ok' if rec.success else 'FAIL'} {rec.steps} steps {rec.wall_s:.1f}s", file=sys.stderr, flush=True)
    kb_wall = time.perf_counter() - t0
    sc_wall = 0.0
    if not args.no_scripted:
        scripted = domain.baselines()["scripted"]
        t0 = time.perf_counter()
        for spec in specs:
            rec = scripted(spec)
            _add(sc_rows, spec.family, rec["success"], rec["steps"], rec["wall_s"])
            if args.progress:
                print(f"scripted {spec.episode_id}: {'ok' if rec['success'] else 'FAIL'} {rec['steps']} steps", file=sys.stderr, flush=True)
        sc_wall = time.perf_counter() - t0
    return {"bank": args.bank, "split": args.split, "episodes_per_task": args.episodes, "kb": str(kb), "kb_rows": kb_rows, "scripted_rows": sc_rows, "kb_wall_s": kb_wall, "scripted_wall_s": sc_wall, "failures": failures}


def _rate(r: dict | None) -> str:
    return f"{r['ok']}/{r['n']}" if r and r["n"] else "-"


def _line(task: str, r: dict, s: dict | None) -> str:
    kb_s = r["wall"] / r["n"] if r["n"] else 0.0
    sc_s = s["wall"] / s["n"] if s and s["n"] else 0.0
    steps = lambda x: f"{x['steps'] / x['ok']:.0f}" if x and x["ok"] else "-"  # noqa: E731
    ratio = f"{kb_s / sc_s:.2f}x" if sc_s else "-"
    share = f"{100 * r['engine'] / r['wall']:.0f}%" if r["wall"] else "-"
    return f"| {task} | {_rate(r)} | {_rate(s)} | {steps(r)} | {steps(s)} | {kb_s:.1f} | {sc_s:.1f} | {ratio} | {share} |"


def table(res: dict) -> str:
    out = [
        f"RoboSuite {res['bank']} split={res['split']} episodes/task={res['episodes_per_task']} kb={res['kb']}",
        "",
        "| task | KB success | scripted success | KB steps | scripted steps | KB s/ep | scripted s/ep | wall ratio | engine share |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    tot_kb, tot_sc = _row(), _row()
    for task, r in res["kb_rows"].items():
        s = res["scripted_rows"].get(task)
        for tot, row in ((tot_kb, r), (tot_sc, s)):
            if row:
                for k in tot:
                    tot[k] += row[k]
        out.append(_line(task, r, s))
    out.append(_line("**all**", tot_kb, tot_sc if tot_sc["n"] else None))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bank", default="single_arm", help="single_arm or a task name (default single_arm)")
    ap.add_argument("--split", default="heldout", choices=("train", "heldout"))
    ap.add_argument("--episodes", type=int, default=5, help="episodes per task (default 5)")
    ap.add_argument("--kb", help="KB file (default kb/robosuite/robosuite.kb)")
    ap.add_argument("--no-scripted", action="store_true", help="skip the scripted baseline")
    ap.add_argument("--json", help="also write the raw numbers as JSON to this file")
    ap.add_argument("--progress", action="store_true", help="one line per episode on stderr")
    args = ap.parse_args(argv)
    res = run(args)
    print(table(res))
    print(f"\nwall: KB {res['kb_wall_s']:.1f}s, scripted {res['scripted_wall_s']:.1f}s")
    if res["failures"]:
        print(f"KB failures ({len(res['failures'])}): " + ", ".join(res["failures"]))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
