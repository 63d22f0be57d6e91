"""Per-seed success and wall time of a Predicators domain's KB policy, as a Markdown table.

    python benchmarks/predicators/per_seed.py --domain cover --seeds 0-9 [--workers 1]

Runs ``kintsugi run --domain D --bank seed:S --json FILE`` once per seed (a fresh process
each, so every seed pays its own start-up: KB compile, imports) and prints one row per seed
with solved/total, mean steps and the run's own ``wall_s`` (the rollout, excluding imports),
beside the upstream oracle figures of the fixtures README when given ``--oracle``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

#: upstream oracle (bilevel planning) on the same test tasks, from the fixtures README:
#: env -> seed -> (solved, wall s)
ORACLE = {
    "cover": {0: (50, 2.1), 1: (50, 3.0), 2: (50, 2.1), 3: (50, 1.6), 4: (50, 1.6), 5: (50, 1.9), 6: (50, 1.8), 7: (50, 2.0), 8: (50, 2.5), 9: (50, 3.4)},
    "blocks": {0: (50, 16.4), 1: (50, 21.1), 2: (48, 25.7), 3: (50, 21.1), 4: (50, 14.0), 5: (50, 13.4), 6: (50, 22.3), 7: (50, 21.9), 8: (50, 19.8), 9: (50, 18.7)},
    "painting": {0: (50, 31.1), 1: (50, 28.9), 2: (48, 55.5), 3: (50, 20.5), 4: (50, 37.3), 5: (50, 34.9), 6: (50, 26.1), 7: (50, 26.9), 8: (50, 43.0), 9: (50, 30.3)},
    "pybullet_cover": {0: (48, 41.6), 1: (50, 47.1)},
}


def seeds_of(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", required=True)
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--limit", type=int, help="first N tasks of each seed")
    ap.add_argument("--kb")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for s in seeds_of(args.seeds):
            out = Path(tmp) / f"seed{s}.json"
            cmd = ["kintsugi", "run", "--domain", args.domain, "--bank", f"seed:{s}", "--workers", str(args.workers), "--no-progress", "--json", str(out), "--out", str(Path(tmp) / f"runs{s}")]
            if args.limit:
                cmd += ["--limit", str(args.limit)]
            if args.kb:
                cmd += ["--kb", args.kb]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                print(proc.stderr, file=sys.stderr)
                return proc.returncode
            summ = json.loads(out.read_text())
            rows.append((s, summ["solved"], summ["total"], summ["mean_steps"], summ["wall_s"]))
            print(f"seed {s}: {summ['solved']}/{summ['total']} wall {summ['wall_s']:.1f}s", file=sys.stderr)
    oracle = ORACLE.get(args.domain, {})
    print("| env | seed | KB solved | mean steps | KB wall s | oracle solved | oracle wall s |")
    print("|---|---|---|---|---|---|---|")
    for s, solved, total, steps, wall in rows:
        o = oracle.get(s)
        print(f"| {args.domain} | {s} | {solved}/{total} | {steps} | {wall:.1f} | {f'{o[0]}/50' if o else '–'} | {o[1] if o else '–'} |")
    solved = sum(r[1] for r in rows)
    total = sum(r[2] for r in rows)
    wall = sum(r[4] for r in rows)
    osolved = sum(oracle[s][0] for s, *_ in rows if s in oracle)
    owall = sum(oracle[s][1] for s, *_ in rows if s in oracle)
    print(f"| {args.domain} | all | {solved}/{total} | | {wall:.1f} | {osolved}/{50 * sum(1 for s, *_ in rows if s in oracle)} | {owall:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
