"""MetaWorld MT10/MT50: the KB policy beside MetaWorld's own scripted policies, per task.

    python benchmarks/metaworld/run_mt.py --bank mt10 --split heldout --episodes 50
    python benchmarks/metaworld/run_mt.py --bank mt50 --split heldout --episodes 20 --json mt50.json
    python benchmarks/metaworld/run_mt.py --bank reach-v3 --episodes 5 --no-scripted

One process (no pool): every episode of the bank runs with the KB (engine decision cache
on, as in `kintsugi run`), then the same episodes (same tasks, seeds, 500-step horizon,
success = info["success"] at any step) with the scripted policy. Prints a Markdown table
per task: success, mean steps of the solved episodes and wall seconds per episode for
both, the KB/scripted wall-time ratio, and the engine's share of the KB's time and cache
hit rate. Numbers go to benchmarks/RESULTS.md.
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
    return {"n": 0, "ok": 0, "steps": 0, "wall": 0.0, "engine": 0.0, "decisions": 0, "hits": 0}


def run(args) -> dict:
    domain = get_domain("metaworld")
    specs = domain.episodes(args.bank, split=args.split, episodes=args.episodes)
    kb = args.kb or domain.default_kb()
    engine = Engine.from_file(kb)
    kb_rows: "OrderedDict[str, dict]" = OrderedDict()
    sc_rows: "OrderedDict[str, dict]" = OrderedDict()
    failures: list[str] = []
    t0 = time.perf_counter()
    for spec in specs:
        d0, h0 = engine.stats["decisions"], engine.stats["cache_hits"]
        rec = run_episode(engine, domain, spec, keep_log=False)
        r = kb_rows.setdefault(spec.family, _row())
        r["n"] += 1
        r["ok"] += int(rec.success)
        r["steps"] += rec.steps if rec.success else 0
        r["wall"] += rec.wall_s
        r["engine"] += rec.engine_s
        r["decisions"] += engine.stats["decisions"] - d0
        r["hits"] += engine.stats["cache_hits"] - h0
        if not rec.success:
            failures.append(spec.episode_id + (f" ({rec.error})" if rec.error else ""))
        if args.progress:
            print(f"kb {spec.episode_id}: {'ok' if rec.success else 'FAIL'} {rec.steps} steps {rec.wall_s:.2f}s", file=sys.stderr)
    kb_wall = time.perf_counter() - t0
    sc_wall = 0.0
    if not args.no_scripted:
        scripted = domain.baselines()["scripted"]
        t0 = time.perf_counter()
        for spec in specs:
            rec = scripted(spec)
            r = sc_rows.setdefault(spec.family, _row())
            r["n"] += 1
            r["ok"] += int(rec["success"])
            r["steps"] += rec["steps"] if rec["success"] else 0
            r["wall"] += rec["wall_s"]
        sc_wall = time.perf_counter() - t0
    return {
        "bank": args.bank,
        "split": args.split,
        "episodes_per_task": args.episodes,
        "kb": str(kb),
        "kb_rows": kb_rows,
        "scripted_rows": sc_rows,
        "kb_wall_s": kb_wall,
        "scripted_wall_s": sc_wall,
        "failures": failures,
    }


def _rate(r: dict | None) -> str:
    return f"{r['ok']}/{r['n']} ({100 * r['ok'] / r['n']:.1f}%)" if r and r["n"] else "-"


def _steps(r: dict | None) -> str:
    return f"{r['steps'] / r['ok']:.0f}" if r and r["ok"] else "-"


def table(res: dict) -> str:
    out = [
        f"MetaWorld {res['bank']} split={res['split']} episodes/task={res['episodes_per_task']} kb={res['kb']}",
        "",
        "| task | KB success | scripted success | KB steps | scripted steps | KB s/ep | scripted s/ep | wall ratio | engine share | cache hits |",
        "|---|---|---|---|---|---|---|---|---|---|",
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


def _line(task: str, r: dict, s: dict | None) -> str:
    kb_s = r["wall"] / r["n"] if r["n"] else 0.0
    sc_s = s["wall"] / s["n"] if s and s["n"] else 0.0
    ratio = f"{kb_s / sc_s:.1f}x" if sc_s else "-"
    share = f"{100 * r['engine'] / r['wall']:.0f}%" if r["wall"] else "-"
    hits = f"{100 * r['hits'] / r['decisions']:.0f}%" if r["decisions"] else "-"
    sc_wall = f"{sc_s:.3f}" if s else "-"
    return f"| {task} | {_rate(r)} | {_rate(s)} | {_steps(r)} | {_steps(s)} | {kb_s:.3f} | {sc_wall} | {ratio} | {share} | {hits} |"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bank", default="mt10", help="mt10, mt50 or a task name (default mt10)")
    ap.add_argument("--split", default="heldout", choices=("train", "heldout"))
    ap.add_argument("--episodes", type=int, default=50, help="episodes per task (default 50)")
    ap.add_argument("--kb", help="KB file (default kb/metaworld/metaworld.kb)")
    ap.add_argument("--no-scripted", action="store_true", help="skip the scripted baseline")
    ap.add_argument("--json", help="also write the raw numbers as JSON to this file")
    ap.add_argument("--progress", action="store_true", help="one line per KB episode on stderr")
    args = ap.parse_args(argv)
    res = run(args)
    print(table(res))
    print(f"\nwall: KB {res['kb_wall_s']:.1f}s, scripted {res['scripted_wall_s']:.1f}s")
    if res["failures"]:
        print(f"KB failures ({len(res['failures'])}): " + ", ".join(res["failures"][:40]) + (" ..." if len(res["failures"]) > 40 else ""))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
