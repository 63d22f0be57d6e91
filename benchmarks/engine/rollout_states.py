"""The engine on the states of real rollouts, decided again in rollout order.

    python benchmarks/engine/rollout_states.py --domain metaworld --bank mt10 --split train --episodes 2
    python benchmarks/engine/rollout_states.py --domain textcraft --bank all --limit 150

Rolls the bank out once with the domain's KB (fast path, as ``kintsugi run`` does) and
keeps every decided state. Then a fresh engine (decision cache off) decides those states
in rollout order, ``--passes`` times; the first pass writes the clause functions and fills
the memo statistics (the cost at engine start), the later ones are the steady state a long
run sees. The memo is emptied before every pass: a long run meets new states, not these
same ones again. Prints thread CPU ms per decision of the first and the best later pass, and a
digest of the decisions (action, rule, calls, effects, fields), so that two builds can be
compared state for state. Use train/dev splits: it rolls the bank out.
"""

from __future__ import annotations

import argparse
import hashlib
import time

from kintsugi.engine import Engine
from kintsugi.runner import run_episode

from banks import add_bank_args, bank_specs  # noqa: E402  (this folder)


def main() -> None:
    ap = argparse.ArgumentParser()
    add_bank_args(ap)
    ap.add_argument("--passes", type=int, default=4)
    args = ap.parse_args()
    domain, specs, kw = bank_specs(args)
    kb = domain.default_kb()
    recorder = Engine.from_file(kb)
    states = []
    decide = recorder.decide

    def keep(state, **options):
        states.append(state)
        return decide(state, **options)

    recorder.decide = keep  # type: ignore[method-assign]
    for spec in specs:
        run_episode(recorder, domain, spec, keep_log=False)
    eng = Engine.from_file(kb, cache_size=0)
    clk = time.thread_time
    times, digest = [], ""
    for _ in range(max(1, args.passes)):
        if eng.fast is not None:
            eng.fast.memo.clear()
        h = hashlib.sha256()
        t0 = clk()
        for s in states:
            d = eng.decide(s, validate=False, trace=False)
            h.update(repr((d.status, d.action, d.rule_key, d.calls, d.effects, d.fields, d.failed_effects)).encode())
        times.append((clk() - t0) * 1000 / max(1, len(states)))
        digest = h.hexdigest()[:16]
    later = min(times[1:]) if len(times) > 1 else times[0]
    print(f"{args.domain} {args.bank} {kw or ''}: {len(specs)} episodes, {len(states)} states; "
          f"CPU ms per decision: first pass {times[0]:.3f}, steady {later:.3f}; fast path {eng.stats['fast']}/{eng.stats['decisions']}; digest {digest}")


if __name__ == "__main__":
    main()
