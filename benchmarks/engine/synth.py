"""Synthetic KBs and states for the engine benchmark (seeded, reproducible)."""

from __future__ import annotations

import random

N_PROPS = 10


def synthetic_kb(rules: int, seed: int = 0) -> str:
    rng = random.Random(seed)
    out = [
        "kb synth.",
        "type obj.",
        "raw item(obj).",
        "raw prop(obj, int).",
        "raw link(obj, obj).",
        "raw level(obj, int).",
        "primitive command(str).",
        "threshold high = 50 in [0, 100].",
        "pred blocked(obj) { blocked(O) :- link(O, P), prop(P, 0). }",
        "pred hot(obj) { hot(O) :- level(O, L), L > high. }",
        "skill ACT(O: obj) = command(\"act {O}\").",
        "skill PAIR(O: obj, P: obj) = command(\"pair {O} {P}\").",
        "operator act(O: obj) pre item(O) skill ACT(O).",
        "operator pair(O: obj, P: obj) pre item(O), item(P) skill PAIR(O, P).",
    ]
    for i in range(rules):
        k, k2 = rng.randrange(N_PROPS), rng.randrange(N_PROPS)
        prio = rng.randrange(1000)
        shape = rng.randrange(4)
        if shape == 0:
            body, act = f"prop(O, {k}), not blocked(O)", "act(O)"
        elif shape == 1:
            body, act = f"prop(O, {k}), prop(O, {k2}), hot(O)", "act(O)"
        elif shape == 2:
            body, act = f"link(O, P), prop(P, {k}), not prop(O, {k2})", "pair(O, P)"
        else:
            body, act = f"level(O, L), L < {rng.randrange(100)}, prop(O, {k})", "act(O)"
        out.append(f"rule R{i} priority {prio} when {body} do {act}.")
    return "\n".join(out) + "\n"


def synthetic_state(facts: int, seed: int) -> list[tuple]:
    """About ``facts`` raw facts over a universe that grows with the state size."""
    rng = random.Random(seed)
    n_obj = max(5, facts // 5)
    objs = [f"o{i}" for i in range(n_obj)]
    out: set[tuple] = set()
    for o in objs:
        out.add(("item", o))
        out.add(("level", o, rng.randrange(100)))
    while len(out) < facts:
        r = rng.random()
        o = rng.choice(objs)
        if r < 0.6:
            out.add(("prop", o, rng.randrange(N_PROPS)))
        else:
            out.add(("link", o, rng.choice(objs)))
    return sorted(out, key=str)[:facts] if len(out) > facts else sorted(out, key=str)
