"""Decision latency and memory of the clingo executor, beside the pure-Python reference.

    python benchmarks/engine/bench.py            # full grid R in {20,100,1000} x F in {50,500,5000}
    python benchmarks/engine/bench.py --quick    # a smaller grid

For every cell: p50/p95 milliseconds per decision over distinct states (no cache hits),
the same for kintsugi.reference (plain Python first-match on the same KB and states),
their ratio, the cost of a cache hit, and peak RSS. Then RSS growth over 10,000
decisions with the cache disabled. Prints a Markdown table (paste into RESULTS.md).
"""

from __future__ import annotations

import argparse
import gc
import os
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from synth import synthetic_kb, synthetic_state  # noqa: E402

from kintsugi.checker import check  # noqa: E402
from kintsugi.engine import Engine, State  # noqa: E402
from kintsugi.reference import ReferenceInterpreter  # noqa: E402
from kintsugi.syntax import kb_from_text  # noqa: E402


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def cell(rules: int, facts: int, n: int) -> dict:
    checked = check(kb_from_text(synthetic_kb(rules), f"synth{rules}.kb"))
    engine = Engine(checked)
    ref = ReferenceInterpreter(checked)
    states = [State.of(synthetic_state(facts, seed)) for seed in range(n)]
    engine.decide(states[0])
    ref.decide(states[0])
    t_eng, t_ref = [], []
    agree = 0
    for s in states[1:]:
        t = time.perf_counter()
        d = engine.decide(s)
        t_eng.append((time.perf_counter() - t) * 1000)
        t = time.perf_counter()
        r = ref.decide(s)
        t_ref.append((time.perf_counter() - t) * 1000)
        agree += int(r.action == d.action and r.rule_key == d.rule_key)
    t = time.perf_counter()
    for _ in range(200):
        engine.decide(states[1])
    hit_us = (time.perf_counter() - t) / 200 * 1e6
    return {
        "R": rules,
        "F": facts,
        "eng_p50": statistics.median(t_eng),
        "eng_p95": pct(t_eng, 0.95),
        "ref_p50": statistics.median(t_ref),
        "ref_p95": pct(t_ref, 0.95),
        "hit_us": hit_us,
        "agree": f"{agree}/{len(states) - 1}",
        "rss": rss_mb(),
    }


def rss_growth(decisions: int, rules: int = 100, facts: int = 50) -> tuple[float, float, float]:
    engine = Engine(check(kb_from_text(synthetic_kb(rules), "synth.kb")), cache_size=0)
    pool = [State.of(synthetic_state(facts, seed)) for seed in range(500)]
    for s in pool[:50]:
        engine.decide(s)
    gc.collect()
    start = rss_mb()
    t = time.perf_counter()
    for i in range(decisions):
        engine.decide(pool[i % len(pool)])
    wall = time.perf_counter() - t
    gc.collect()
    return start, rss_mb(), wall / decisions * 1000


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--decisions", type=int, default=10_000)
    args = ap.parse_args()
    grid = [(20, 50), (100, 500), (1000, 500)] if args.quick else [(r, f) for r in (20, 100, 1000) for f in (50, 500, 5000)]
    print(f"clingo executor vs plain-Python reference; {os.cpu_count()} cores; ms per decision over distinct states\n")
    print("| rules R | facts F | kintsugi p50 | p95 | reference p50 | p95 | ratio p50 | cache hit | same action | RSS MB |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r, f in grid:
        n = 41 if f <= 500 else 11
        c = cell(r, f, n)
        print(
            f"| {c['R']} | {c['F']} | {c['eng_p50']:.2f} | {c['eng_p95']:.2f} | {c['ref_p50']:.2f} | {c['ref_p95']:.2f} "
            f"| {c['eng_p50'] / c['ref_p50']:.1f}x | {c['hit_us']:.1f} us | {c['agree']} | {c['rss']:.0f} |",
            flush=True,
        )
    start, end, ms = rss_growth(args.decisions)
    print(f"\nRSS over {args.decisions} decisions (R=100, F=50, cache off, 500 distinct states): {start:.1f} MB -> {end:.1f} MB (growth {end - start:+.1f} MB), {ms:.2f} ms/decision")


if __name__ == "__main__":
    main()
