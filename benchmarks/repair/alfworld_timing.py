"""Per-episode time of ALFWorld rollouts in one process, as the repair benchmark's in-process
gate plays them: the unmutated KB on the benchmark's focus bank (one game per family of
dev_seen), several passes (a later pass replays the same games, as every candidate does).

    python benchmarks/repair/alfworld_timing.py --passes 2            # with the game cache
    KINTSUGI_ALFWORLD_CACHE=0 python benchmarks/repair/alfworld_timing.py --passes 2   # without

Prints wall and CPU seconds per pass and a digest of every pass's records (the steps'
states, decisions and calls), which must not depend on the cache.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


def main(argv=None) -> int:
    import run as R
    from kintsugi.checker import check
    from kintsugi.engine import Engine
    from kintsugi.gate import load_kb
    from kintsugi.registry import get_domain
    from kintsugi.runner import run_episode

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--passes", type=int, default=2)
    args = ap.parse_args(argv)
    focus, _protect, _held = R.banks_for("alfworld", argparse.Namespace(tasks=None))
    kb = load_kb(R.ROOT / R.KBS["alfworld"])
    engine, dom = Engine(check(kb)), get_domain("alfworld")
    specs = focus.specs()
    cache = os.environ.get("KINTSUGI_ALFWORLD_CACHE", "1")
    for p in range(args.passes):
        t, c = time.perf_counter(), time.process_time()
        recs = [run_episode(engine, dom, s, save_traces="all") for s in specs]
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        digest = hashlib.sha256(repr([(r.episode_id, r.success, r.steps, r.steps_log) for r in recs]).encode()).hexdigest()[:16]
        print(f"pass {p + 1} (KINTSUGI_ALFWORLD_CACHE={cache}): {len(specs)} episodes, {sum(r.success for r in recs)} solved, "
              f"{sum(r.steps for r in recs)} steps; {wall:.2f} s wall ({wall / len(specs):.2f} s/episode), "
              f"{cpu:.2f} s CPU ({cpu / len(specs):.2f} s/episode); in the env {sum(r.env_s for r in recs):.2f} s, "
              f"in the engine {sum(r.engine_s for r in recs):.2f} s; records {digest}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
