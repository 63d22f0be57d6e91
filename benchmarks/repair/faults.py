"""Seeded faults for the repair benchmark: KB mutations and environment drift.

KB mutations (each one edit of the unmutated KB that still type-checks):

* ``drop_literal``: a literal of a rule or recovery guard or of a monitor trigger dropped;
* ``threshold``: a threshold set to another value within its bounds (the bounds, +-1,
  +-1/4 and +-1/2 of the span);
* ``swap_priority``: the priorities of two L4 rules (or two monitors) swapped;
* ``delete_rule``: an L4 rule or recovery rule deleted;
* ``delete_monitor``: a monitor deleted (with its recovery rules, which cannot outlive it);
* ``invert_comparison``: one comparison of a rule guard, monitor trigger or L0/L1 clause
  negated (``<`` becomes ``>=``, ``=`` becomes ``!=``, ...) or reversed (``<`` becomes ``>``).

Environment drift (``drift``) changes the world, not the KB, so no inverse edit exists:
see :mod:`drift`.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, replace

from kintsugi import ir
from kintsugi.checker import check
from kintsugi.errors import KBError
from kintsugi.syntax import format_kb

MUTATIONS = ("drop_literal", "threshold", "swap_priority", "delete_rule", "delete_monitor", "invert_comparison")
NEGATE = {"<": ">=", ">=": "<", ">": "<=", "<=": ">", "=": "!=", "!=": "="}
REVERSE = {"<": ">", ">": "<", "<=": ">=", ">=": "<="}


@dataclass(frozen=True)
class Fault:
    fault_id: str
    cls: str
    description: str
    kb_text: str = ""  # the mutated KB (canonical text); empty for drift
    drift: str = ""  # drift name for the domain's drift table; empty for mutations

    def __post_init__(self) -> None:
        if self.cls not in MUTATIONS + ("drift",):
            raise ValueError(f"unknown fault class {self.cls!r}")
        if (self.cls == "drift") != bool(self.drift) or (self.cls != "drift") != bool(self.kb_text):
            raise ValueError(f"fault {self.fault_id}: a mutation carries a KB text, a drift carries a drift name")


def _valid(kb: ir.KB, entries: list) -> ir.KB | None:
    new = kb.replace_entries(tuple(entries))
    try:
        check(new)
    except KBError:
        return None
    return new


def _replace_at(kb: ir.KB, i: int, new_entry) -> list:
    ents = list(kb.entries)
    ents[i] = new_entry
    return ents


def threshold_values(t: ir.Threshold) -> list[int]:
    """Values a threshold fault sets: the bounds, +-1 and +-1/4, +-1/2 of the span, within the bounds."""
    span = t.hi - t.lo
    cands = {t.lo, t.hi, t.value - 1, t.value + 1}
    for frac in (4, 2):
        step = max(1, span // frac)
        cands |= {t.value - step, t.value + step}
    return sorted(v for v in cands if t.lo <= v <= t.hi and v != t.value)


def mutation_pool(kb: ir.KB) -> dict[str, list[tuple[str, list]]]:
    """Every candidate mutation per class, as (description, entries), in KB order (unchecked).

    Sites: ``drop_literal`` every literal of a rule guard, recovery guard or monitor trigger;
    ``threshold`` every threshold to each of :func:`threshold_values`; ``swap_priority``
    every pair of L4 rules, and every pair of monitors, of different priorities;
    ``delete_rule`` every L4 rule and recovery rule; ``delete_monitor`` every monitor;
    ``invert_comparison`` every comparison of a guard, trigger or clause body, negated
    (``<`` -> ``>=``) and, for an ordering, reversed (``<`` -> ``>``)."""
    pool: dict[str, list[tuple[str, list]]] = {c: [] for c in MUTATIONS}
    ents = list(kb.entries)
    rules = [(i, e) for i, e in enumerate(ents) if isinstance(e, ir.Rule)]
    monitors = [(i, e) for i, e in enumerate(ents) if isinstance(e, ir.Monitor) and e.priority is not None]
    for i, e in enumerate(ents):
        for where, lits, rebuild in _literal_sites(e, guards_only=True):
            for j, l in enumerate(lits):
                pool["drop_literal"].append((f"{e.key}{where}: drop {l.dsl()}", _replace_at(kb, i, rebuild(lits[:j] + lits[j + 1 :]))))
        if isinstance(e, ir.Threshold) and e.hi > e.lo:
            for v in threshold_values(e):
                pool["threshold"].append((f"{e.key}: {e.value} -> {v}", _replace_at(kb, i, replace(e, value=v))))
        if isinstance(e, (ir.Rule, ir.Recovery)):
            pool["delete_rule"].append((f"delete {e.key}", ents[:i] + ents[i + 1 :]))
        if isinstance(e, ir.Monitor):
            keep = [x for x in ents if x is not e and not (isinstance(x, ir.Recovery) and x.monitor == e.name)]
            pool["delete_monitor"].append((f"delete {e.key}", keep))
        for where, lits, rebuild in _literal_sites(e):
            for j, l in enumerate(lits):
                if isinstance(l, ir.Cmp):
                    for op in (NEGATE[l.op], REVERSE.get(l.op)):
                        if op is None:
                            continue
                        new_lits = lits[:j] + (ir.Cmp(op, l.left, l.right),) + lits[j + 1 :]
                        pool["invert_comparison"].append((f"{e.key}{where}: {l.dsl()} -> {op}", _replace_at(kb, i, rebuild(new_lits))))
    for group in (rules, monitors):
        for a in range(len(group)):
            for b in range(a + 1, len(group)):
                (i, x), (j, y) = group[a], group[b]
                if x.priority != y.priority:
                    new = list(ents)
                    new[i], new[j] = replace(x, priority=y.priority), replace(y, priority=x.priority)
                    pool["swap_priority"].append((f"swap {x.key} ({x.priority}) and {y.key} ({y.priority})", new))
    return pool


def _literal_sites(e, guards_only: bool = False):
    if isinstance(e, (ir.Rule, ir.Recovery)):
        yield "", e.guard, lambda lits, e=e: replace(e, guard=lits)
    elif isinstance(e, ir.Monitor):
        yield "", e.trigger, lambda lits, e=e: replace(e, trigger=lits)
    elif isinstance(e, ir.Relation) and e.kind in ("field", "ground", "pred") and not guards_only:
        for ci, c in enumerate(e.clauses):
            yield f"[clause {ci + 1}]", c.body, lambda lits, e=e, ci=ci, c=c: replace(e, clauses=e.clauses[:ci] + (replace(c, body=lits),) + e.clauses[ci + 1 :])


def mutations(kb: ir.KB, seed: int, classes: tuple[str, ...] = MUTATIONS):
    """Seeded faults, round-robin over the classes, each class in a seeded order; only KBs that type-check."""
    rng = random.Random(seed)
    pool = mutation_pool(kb)
    queues = {}
    for c in classes:
        items = list(pool[c])
        rng.shuffle(items)
        queues[c] = items
    n = 0
    while any(queues.values()):
        for c in classes:
            while queues[c]:
                desc, ents = queues[c].pop(0)
                new = _valid(kb, ents)
                if new is None:
                    continue
                n += 1
                yield Fault(f"{c}-{n:03d}", c, desc, kb_text=format_kb(new))
                break
