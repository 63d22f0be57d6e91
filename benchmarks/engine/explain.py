"""What reporting a failed episode costs: its rollout, then every step decided again with its
proof trace (``run_episode``'s step log, what `kintsugi run` writes to failed_traces.jsonl).

    python benchmarks/engine/explain.py --domain textcraft --bank all --episode textcraft_496

The engine first plays ``--warm`` other episodes of the bank (a worker's engine is warm when
an episode fails), then the episode once without its log (untimed: its states and decisions
are then in the engine's caches, as in a worker, where the log is built right after the
rollout), then again with the log, its decision cache emptied first. Printed: process CPU
seconds of the rollout and of the episode with its log, and a digest of the log (paths of
the KB written as ``KB``), which must not change when only the speed does.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import time

from kintsugi.engine import Engine
from kintsugi.episode import run_episode

from banks import add_bank_args, bank_specs  # noqa: E402  (this folder)


def main() -> None:
    ap = argparse.ArgumentParser()
    add_bank_args(ap)
    ap.add_argument("--episode", required=True, help="episode id (one the KB fails, to be reported)")
    ap.add_argument("--warm", type=int, default=20, help="other episodes played first (default 20)")
    args = ap.parse_args()
    domain, specs, _kw = bank_specs(args)
    spec = next((s for s in specs if s.episode_id == args.episode), None)
    if spec is None:
        raise SystemExit(f"no episode {args.episode} in {args.domain}:{args.bank}")
    kb = domain.default_kb()
    eng = Engine.from_file(kb)
    if eng.fast is not None:
        eng.fast.prepare()
    for s in [s for s in specs if s.episode_id != args.episode][: args.warm]:
        run_episode(eng, domain, s, keep_log=False)
    run_episode(eng, domain, spec, keep_log=False)
    eng.cache.clear()
    c = time.process_time()
    rec = run_episode(eng, domain, spec, keep_log=False)
    rollout = time.process_time() - c
    eng.cache.clear()
    c = time.process_time()
    rec = run_episode(eng, domain, spec)
    whole = time.process_time() - c
    text = json.dumps(rec.steps_log, sort_keys=True, default=str).replace(os.path.dirname(os.path.dirname(os.path.abspath(kb))), "KB")
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    print(
        f"{spec.episode_id}: success {rec.success}, {rec.steps} steps; CPU rollout {rollout:.3f} s, "
        f"with its log {whole:.3f} s ({len(rec.steps_log)} steps explained); log digest {digest}; load {os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main()
