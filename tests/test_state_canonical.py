"""State.of: frozen, deduplicated and sorted exactly as the plain definition says.

The rollout path caches each plain fact's sort key and sorts by one string per fact
(kintsugi.facts._canonical); this checks it against the definition (lists frozen to
tuples, a set, sorted by (type name, text) per argument) on random facts, texts with
NUL characters and bools among them."""

from __future__ import annotations

import random

from kintsugi.facts import State, _freeze


def reference(facts, prev) -> State:
    key = lambda f: tuple((type(x).__name__, str(x)) for x in f)  # noqa: E731
    return State(tuple(sorted({_freeze(f) for f in facts}, key=key)), tuple(sorted({_freeze(f) for f in prev}, key=key)))


def test_state_of_matches_its_definition():
    rng = random.Random(7)
    values = [0, 1, 2, 10, -3, "a", "b", "ab", "a\x00b", "a\x00", "", "\x01", "10", "A b", True, ["f", 1], ("f", 1), ["g", ["h", 2]], ("f",), "f"]
    checked = 0
    for _ in range(4000):
        facts = [tuple([rng.choice(["p", "q", "p\x00"])] + [rng.choice(values) for _ in range(rng.randint(0, 3))]) for _ in range(rng.randint(0, 8))]
        prev = [list(f) if rng.random() < 0.3 else f for f in facts[: rng.randint(0, 3)]]
        want = reference(facts, prev)
        for _ in range(2):  # the second time from the cached keys
            got = State.of(facts, prev)
            assert got == want
            assert [[type(x) for x in f] for f in got.facts + got.prev] == [[type(x) for x in f] for f in want.facts + want.prev]
        checked += 1
    assert checked == 4000
