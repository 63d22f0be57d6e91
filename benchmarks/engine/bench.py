"""Decision latency and memory of the engine, beside its fresh-solve path and two baselines.

    python benchmarks/engine/bench.py            # full grid R in {20,100,1000} x F in {50,500,5000}
    python benchmarks/engine/bench.py --quick    # a smaller grid
    python benchmarks/engine/bench.py --stages   # per-stage breakdown at R=100/F=500 only

Times are thread CPU time unless ``--clock wall`` (the machine is shared: wall time then
counts the time other processes hold the cores). For every cell, over distinct states (no decision-cache hits), interleaved state by
state: p50/p95 ms per decision of the engine (fast path), of the same engine grounding
every state with clingo (``Engine(fast=False)``), of a first-match pure-Python
interpreter (``firstmatch.py``: rules in priority order, no proof) and of
the reference oracle tests/oracle/reference.py (plain-Python bottom-up evaluator); the engine's ratio to the
first-match baseline; the cost of a cache hit; peak RSS. Then the per-stage breakdown
(facts, ground/evaluate, select, proof) of both paths at R=100/F=500 and the RSS growth
over ``--decisions`` decisions with the cache off. Prints Markdown (paste into RESULTS.md).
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
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))  # the reference oracle

from firstmatch import FirstMatch  # noqa: E402
from synth import synthetic_kb, synthetic_state  # noqa: E402

from kintsugi.checker import check  # noqa: E402
from kintsugi.engine import Engine, State, fact_to_asp  # noqa: E402
from kintsugi.fastpath import FastModel  # noqa: E402
from kintsugi.proof import Model  # noqa: E402
from oracle.reference import ReferenceInterpreter  # noqa: E402
from kintsugi.syntax import kb_from_text  # noqa: E402


#: the clock of every timing: thread CPU time by default (the machine is shared, and CPU time
#: does not count the time other processes hold the cores), wall time with --clock wall
clock = time.thread_time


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
    fresh = Engine(checked, fast=False)
    first = FirstMatch(checked)
    ref = ReferenceInterpreter(checked)
    states = [State.of(synthetic_state(facts, seed)) for seed in range(n)]
    for d in (engine, fresh, ref):
        d.decide(states[0])
    first.decide(states[0].facts)
    times: dict[str, list[float]] = {"eng": [], "fresh": [], "first": [], "ref": []}
    agree = 0
    for s in states[1:]:
        t = clock()
        d = engine.decide(s)
        times["eng"].append((clock() - t) * 1000)
        t = clock()
        f = fresh.decide(s)
        times["fresh"].append((clock() - t) * 1000)
        t = clock()
        m = first.decide(s.facts)
        times["first"].append((clock() - t) * 1000)
        t = clock()
        r = ref.decide(s)
        times["ref"].append((clock() - t) * 1000)
        fm = m or (None, None)
        agree += int(r.action == d.action == f.action == fm[1] and r.rule_key == d.rule_key == f.rule_key == fm[0] and d.to_dict() == f.to_dict())
    t = clock()
    for _ in range(200):
        engine.decide(states[1])
    hit_us = (clock() - t) / 200 * 1e6
    out = {"R": rules, "F": facts, "hit_us": hit_us, "agree": f"{agree}/{len(states) - 1}", "rss": rss_mb()}
    for k, v in times.items():
        out[k + "_p50"] = statistics.median(v)
        out[k + "_p95"] = pct(v, 0.95)
    return out


def stages(rules: int = 100, facts: int = 500, n: int = 41) -> dict[str, dict[str, float]]:
    """Median ms per stage over distinct states, both paths interleaved.

    fresh solve: facts = rendering the state as ASP text, ground = clingo grounding,
    select = reading the winner, fields, tasks and binding the skill, proof = the proof tree.
    fast path: facts = the state's relations, ground = first-match evaluation down to the
    winner, select and proof as above."""
    checked = check(kb_from_text(synthetic_kb(rules), f"synth{rules}.kb"))
    eng = Engine(checked, cache_size=0)
    states = [State.of(synthetic_state(facts, seed)) for seed in range(n)]
    out: dict[str, dict[str, list[float]]] = {"fresh solve": {}, "fast path": {}}

    def add(path: str, stage: str, dt: float) -> None:
        out[path].setdefault(stage, []).append(dt * 1000)

    for s in states:
        t0 = clock()
        text = "\n".join([fact_to_asp(f) + "." for f in s.facts] + [f"prev({fact_to_asp(f)})." for f in s.prev])
        t1 = clock()
        ctl = eng._ground(text)
        t2 = clock()
        eng._decide_from(Model(ctl, eng.input_preds), False, False)
        t3 = clock()
        ctl = eng._ground(text)
        t4 = clock()
        eng._decide_from(Model(ctl, eng.input_preds), False, True)
        t5 = clock()
        add("fresh solve", "facts", t1 - t0)
        add("fresh solve", "ground", t2 - t1)
        add("fresh solve", "select", t3 - t2)
        add("fresh solve", "proof", (t5 - t4) - (t3 - t2))
        eng.fast.memo.clear()
        t0 = clock()
        m = eng.fast.model(s)
        t1 = clock()
        m.lookup("k_win", 3)
        t2 = clock()
        eng._decide_from(m, False, False)
        t3 = clock()
        eng.fast.memo.clear()
        m = eng.fast.model(s)
        t4 = clock()
        eng._decide_from(m, False, True)
        t5 = clock()
        add("fast path", "facts", t1 - t0)
        add("fast path", "ground", t2 - t1)
        add("fast path", "select", t3 - t2)
        add("fast path", "proof", (t5 - t4) - (t3 - t1))
    return {p: {k: statistics.median(v) for k, v in st.items()} for p, st in out.items()}


def rss_growth(decisions: int, rules: int = 100, facts: int = 500) -> tuple[float, float, float]:
    engine = Engine(check(kb_from_text(synthetic_kb(rules), "synth.kb")), cache_size=0)
    pool = [State.of(synthetic_state(facts, seed)) for seed in range(500)]
    for s in pool[:50]:
        engine.decide(s)
    gc.collect()
    start = rss_mb()
    t = clock()
    for i in range(decisions):
        engine.decide(pool[i % len(pool)])
    wall = clock() - t
    gc.collect()
    return start, rss_mb(), wall / decisions * 1000


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--stages", action="store_true", help="only the per-stage breakdown at R=100/F=500")
    ap.add_argument("--decisions", type=int, default=100_000, help="decisions for the RSS growth run (0: skip)")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu", help="thread CPU time (default) or wall time")
    args = ap.parse_args()
    global clock
    clock = time.thread_time if args.clock == "cpu" else time.perf_counter
    print(f"clock: {'thread CPU time' if args.clock == 'cpu' else 'wall time'}; load average {os.getloadavg()[0]:.1f} at start")
    if not args.stages:
        grid = [(20, 50), (100, 500), (1000, 500)] if args.quick else [(r, f) for r in (20, 100, 1000) for f in (50, 500, 5000)]
        print(f"engine (fast path) vs its fresh clingo solve, a first-match Python interpreter and the reference; {os.cpu_count()} cores; ms per decision over distinct states\n")
        print("| rules R | facts F | engine p50 | p95 | fresh solve p50 | p95 | first-match p50 | p95 | reference p50 | engine / first-match | cache hit | same decision | RSS MB |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r, f in grid:
            n = 41 if f <= 500 else 11
            c = cell(r, f, n)
            print(
                f"| {c['R']} | {c['F']} | {c['eng_p50']:.2f} | {c['eng_p95']:.2f} | {c['fresh_p50']:.2f} | {c['fresh_p95']:.2f} "
                f"| {c['first_p50']:.2f} | {c['first_p95']:.2f} | {c['ref_p50']:.2f} | {c['eng_p50'] / c['first_p50']:.1f}x "
                f"| {c['hit_us']:.1f} us | {c['agree']} | {c['rss']:.0f} |",
                flush=True,
            )
    st = stages()
    print("\nper-stage median ms at R=100/F=500 (facts, ground = clingo grounding or fast-path evaluation, select, proof):\n")
    print("| path | facts | ground | select | proof | total without proof |")
    print("|---|---:|---:|---:|---:|---:|")
    for path, v in st.items():
        print(f"| {path} | {v['facts']:.2f} | {v['ground']:.2f} | {v['select']:.2f} | {v['proof']:.2f} | {v['facts'] + v['ground'] + v['select']:.2f} |", flush=True)
    if args.decisions:
        start, end, ms = rss_growth(args.decisions)
        print(f"\nRSS over {args.decisions} decisions (R=100, F=500, cache off, 500 distinct states): {start:.1f} MB -> {end:.1f} MB (growth {end - start:+.1f} MB), {ms:.2f} ms/decision")


if __name__ == "__main__":
    main()
