"""KB policy (fast path and fresh solve) beside a domain's peer baseline, episode by episode.

    python benchmarks/engine/episodes.py --domain metaworld --bank mt10 --split heldout --episodes 5 --baseline scripted
    python benchmarks/engine/episodes.py --domain textcraft --bank all --limit 100 --baseline recursive_crafter

Every episode of the bank is run three times in a row, in one process: the KB policy with
the engine's fast path, the same KB with ``Engine(fast=False)`` (every state grounded by
clingo, the engine before the fast path), and the baseline. Interleaving episode by
episode puts the three under the same machine load. For each arm: successes, wall and
process CPU seconds per episode; for the KB arms also the engine's share of the episode
wall time (as ``kintsugi run`` reports it). Ratios are to the baseline.

Before the arms of an episode, its environment is made and reset once, untimed (``--no-warm``
skips it): a domain that builds an environment once per process and task (MetaWorld
compiles its MuJoCo model, about 0.3 s) would otherwise charge that build to whichever
arm runs first.
"""

from __future__ import annotations

import argparse
import time

from kintsugi.engine import Engine
from kintsugi.runner import run_episode

from banks import add_bank_args, bank_specs  # noqa: E402  (this folder)


def main() -> None:
    ap = argparse.ArgumentParser()
    add_bank_args(ap)
    ap.add_argument("--baseline", required=True)
    ap.add_argument("--no-fresh", action="store_true", help="skip the fresh-solve arm")
    ap.add_argument("--no-warm", action="store_true", help="do not make and reset each episode's environment before timing it")
    args = ap.parse_args()
    domain, specs, kw = bank_specs(args)
    kb = domain.default_kb()
    arms = {"fast path": Engine.from_file(kb)}
    if not args.no_fresh:
        arms["fresh solve"] = Engine.from_file(kb, fast=False)
    base = domain.baselines()[args.baseline]
    tot = {name: {"ok": 0, "wall": 0.0, "cpu": 0.0, "engine": 0.0} for name in [*arms, args.baseline]}
    for spec in specs:
        if not args.no_warm:
            env = domain.make_env(spec)
            env.reset()
            env.close()
        for name, eng in arms.items():
            w, c = time.perf_counter(), time.process_time()
            rec = run_episode(eng, domain, spec, keep_log=False)
            t = tot[name]
            t["wall"] += time.perf_counter() - w
            t["cpu"] += time.process_time() - c
            t["ok"] += int(rec.success)
            t["engine"] += rec.engine_s
        w, c = time.perf_counter(), time.process_time()
        r = base(spec)
        t = tot[args.baseline]
        t["wall"] += time.perf_counter() - w
        t["cpu"] += time.process_time() - c
        t["ok"] += int(r["success"])
    n = len(specs)
    b = tot[args.baseline]
    warm = "" if args.no_warm else ", environments warmed untimed"
    print(f"{args.domain} {args.bank} {kw or ''} {n} episodes, interleaved{warm}; baseline {args.baseline}\n")
    print("| arm | success | wall s/ep | CPU s/ep | wall / baseline | CPU / baseline | engine share of wall |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for name, t in tot.items():
        share = f"{100 * t['engine'] / t['wall']:.0f}%" if name in arms and t["wall"] else "-"
        print(f"| {name} | {t['ok']}/{n} | {t['wall'] / n:.3f} | {t['cpu'] / n:.3f} | {t['wall'] / b['wall']:.2f}x | {t['cpu'] / b['cpu']:.2f}x | {share} |")


if __name__ == "__main__":
    main()
