"""Throughput of the rollout backends at 1 and 2 workers.

    python benchmarks/throughput.py                      # ALFWorld valid_seen --limit 8, MetaWorld mt10 --episodes 1
    python benchmarks/throughput.py --alfworld-limit 16 --metaworld-episodes 2 --json out.json

Every configuration is one ``kintsugi run`` process (so imports, Ray's start and the
workers' KB compilation are all inside what is measured); the table is built from the
runs' own summaries. ``steady ep/s`` counts episodes per second after the backend is up
(wall minus ``startup_s``: pool start, or Ray start plus actor creation), which is what
more workers buy on a long bank; ``startup`` and ``overhead`` (wall minus the episodes'
own time divided by the workers) are what the backend costs. ``parallelism`` is the
episodes in flight on average once the workers are up, and ``CPU s / episode`` the
workers' own CPU time per episode: neither depends on how busy the machine is, so they
show whether more workers would pay off on free cores when wall-clock ratios cannot.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(domain: str, bank: list[str], backend: str, workers: int, tmp: Path) -> dict:
    out = tmp / f"{domain}-{backend}-{workers}"
    cmd = [sys.executable, "-m", "kintsugi.cli", "run", "--domain", domain, *bank, "--backend", backend, "--workers", str(workers),
           "--no-progress", "--out", str(out), "--json", str(out) + ".json"]
    env = dict(os.environ, LITELLM_LOCAL_MODEL_COST_MAP="True", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    env.pop("RAY_ADDRESS", None)
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    s = json.loads(Path(str(out) + ".json").read_text())
    b = s["backend"]
    steady = max(1e-9, b["wall_s"] - b["startup_s"])
    return {
        "domain": domain, "bank": " ".join(bank), "backend": backend, "workers": workers, "episodes": s["total"], "solved": s["solved"],
        "errored": s["errored"], "wall_s": s["wall_s"], "startup_s": b["startup_s"], "steady_eps": round(s["total"] / steady, 3),
        "overhead_s": b["overhead_s"], "overhead_share": b["overhead_share"], "parallelism": b["parallelism"],
        "cpu_per_episode_s": round(b["cpu_s"] / max(1, s["total"]), 3), "command": " ".join(["kintsugi", *cmd[3:-4]]),
    }


def table(rows: list[dict]) -> str:
    base = {(r["domain"], r["backend"]): r for r in rows if r["workers"] == 1}
    local = {(r["domain"], r["workers"]): r for r in rows if r["backend"] == "local"}
    out = [
        "| bank | backend | workers | solved | wall s | startup s | steady ep/s | speed-up vs 1 worker | parallelism | CPU s / episode | overhead s (share) | wall vs local |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        one = base.get((r["domain"], r["backend"]))
        speed = f"{r['steady_eps'] / one['steady_eps']:.2f}x" if one and r["workers"] > 1 else "-"
        loc = local.get((r["domain"], r["workers"]))
        vs = f"{r['wall_s'] / loc['wall_s']:.2f}x" if loc and r["backend"] != "local" else "-"
        share = f"{100 * r['overhead_share']:.0f}%" if r["overhead_share"] is not None else "-"
        out.append(
            f"| {r['domain']} {r['bank']} | {r['backend']} | {r['workers']} | {r['solved']}/{r['episodes']} | {r['wall_s']:.1f} | "
            f"{r['startup_s']:.1f} | {r['steady_eps']:.2f} | {speed} | {r['parallelism']:.2f} | {r['cpu_per_episode_s']:.2f} | {r['overhead_s']:.1f} ({share}) | {vs} |"
        )
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--alfworld-limit", type=int, default=8)
    ap.add_argument("--metaworld-episodes", type=int, default=1, help="episodes per MT10 task (train seeds)")
    ap.add_argument("--backends", default="local,ray")
    ap.add_argument("--domains", default="alfworld,metaworld")
    ap.add_argument("--json", help="also write the rows as JSON here")
    args = ap.parse_args()
    banks = {
        "alfworld": ["--bank", "valid_seen", "--limit", str(args.alfworld_limit)],
        "metaworld": ["--bank", "mt10", "--split", "train", "--episodes", str(args.metaworld_episodes)],
    }
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for domain in args.domains.split(","):
            for backend in args.backends.split(","):
                for workers in (1, 2):
                    rows.append(run(domain, banks[domain], backend, workers, Path(tmp)))
                    print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
