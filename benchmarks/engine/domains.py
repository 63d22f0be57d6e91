"""The engine on recorded rollout states of every domain: fast path vs fresh solve.

    python benchmarks/engine/domains.py            # every domain in tests/data/states
    python benchmarks/engine/domains.py metaworld  # one domain

For each domain's recorded states (``tests/data/states/<domain>/states.json``, recorded
from that domain's rollouts), both paths decide every state in turn (interleaved, decision
cache off, no proof, as rollouts decide): p50 and mean ms of thread CPU time per decision, their ratio, and
the per-stage medians of each path (facts, ground = clingo grounding or fast-path
evaluation down to the winner, select = winner, fields, tasks and skill binding). The
fast path's memo starts empty and sees the states in rollout order, as in an episode.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

from kintsugi.engine import Engine, State, fact_to_asp
from kintsugi.proof import Model

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "states"


def load(domain: str) -> tuple[str, list[State]]:
    doc = json.loads((DATA / domain / "states.json").read_text(encoding="utf-8"))
    return str(ROOT / doc["kb"]), [State.of([tuple(f) for f in s["facts"]], [tuple(f) for f in s["prev"]]) for s in doc["states"]]


def measure(domain: str) -> dict:
    kb, states = load(domain)
    eng = Engine.from_file(kb, cache_size=0)
    clk = time.thread_time  # CPU time: the machine is shared
    st: dict[str, list[float]] = {k: [] for k in ("fast", "fresh", "f_facts", "f_ground", "f_select", "c_facts", "c_ground", "c_select")}
    same = 0
    for s in states:
        t0 = clk()
        m = eng.fast.model(s)
        t1 = clk()
        m.lookup("k_win", 3)
        t2 = clk()
        a = eng._decide_from(m, False, False)
        t3 = clk()
        text = "\n".join([fact_to_asp(f) + "." for f in s.facts] + [f"prev({fact_to_asp(f)})." for f in s.prev])
        t4 = clk()
        ctl = eng._ground(text)
        t5 = clk()
        b = eng._decide_from(Model(ctl, eng.input_preds), False, False)
        t6 = clk()
        del ctl
        same += int(a.to_dict() == b.to_dict() and a.fields == b.fields)
        for k, v in (("f_facts", t1 - t0), ("f_ground", t2 - t1), ("f_select", t3 - t2), ("fast", t3 - t0),
                     ("c_facts", t4 - t3), ("c_ground", t5 - t4), ("c_select", t6 - t5), ("fresh", t6 - t3)):
            st[k].append(v * 1000)
    out = {"domain": domain, "states": len(states), "same": same}
    for k, v in st.items():
        out[k] = statistics.median(v)
        out[k + "_mean"] = statistics.mean(v)
    return out


def main() -> None:
    domains = sys.argv[1:] or sorted(p.name for p in DATA.iterdir() if (p / "states.json").exists())
    print("| domain | states | fast path p50 | mean | fresh solve p50 | mean | speed-up p50 | fast: facts / ground / select | fresh: facts / ground / select | same decision |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---|---:|")
    for d in domains:
        r = measure(d)
        print(
            f"| {d} | {r['states']} | {r['fast']:.2f} | {r['fast_mean']:.2f} | {r['fresh']:.2f} | {r['fresh_mean']:.2f} | {r['fresh'] / r['fast']:.1f}x "
            f"| {r['f_facts']:.2f} / {r['f_ground']:.2f} / {r['f_select']:.2f} | {r['c_facts']:.2f} / {r['c_ground']:.2f} / {r['c_select']:.2f} | {r['same']}/{r['states']} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
