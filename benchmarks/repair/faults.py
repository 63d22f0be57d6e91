"""Seeded faults for the repair benchmark: KB mutations and environment drift.

KB mutations (each one edit of the unmutated KB that still type-checks):

* ``drop_literal``: a guard literal of a rule, recovery rule or monitor trigger dropped;
* ``threshold``: a threshold set to another value within its bounds;
* ``swap_priority``: the priorities of two L4 rules with different priorities swapped;
* ``delete_rule``: an L4 rule or recovery rule deleted;
* ``delete_monitor``: a monitor deleted (with its recovery rules, which cannot outlive it);
* ``invert_comparison``: one comparison of a rule guard, monitor trigger or L0/L1 clause
  negated (``<`` becomes ``>=``, ``=`` becomes ``!=``, ...).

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


def mutation_pool(kb: ir.KB) -> dict[str, list[tuple[str, list]]]:
    """Every candidate mutation per class, as (description, entries), in KB order (unchecked)."""
    pool: dict[str, list[tuple[str, list]]] = {c: [] for c in MUTATIONS}
    ents = list(kb.entries)
    rules = [(i, e) for i, e in enumerate(ents) if isinstance(e, ir.Rule)]
    for i, e in enumerate(ents):
        if isinstance(e, (ir.Rule, ir.Recovery)) and len(e.guard) >= 2:
            for j, l in enumerate(e.guard):
                pool["drop_literal"].append((f"{e.key}: drop {l.dsl()}", _replace_at(kb, i, replace(e, guard=e.guard[:j] + e.guard[j + 1 :]))))
        if isinstance(e, ir.Monitor) and len(e.trigger) >= 2:
            for j, l in enumerate(e.trigger):
                pool["drop_literal"].append((f"{e.key}: drop {l.dsl()}", _replace_at(kb, i, replace(e, trigger=e.trigger[:j] + e.trigger[j + 1 :]))))
        if isinstance(e, ir.Threshold) and e.hi > e.lo:
            span = e.hi - e.lo
            for v in sorted({e.lo, e.hi, max(e.lo, e.value - max(1, span // 3)), min(e.hi, e.value + max(1, span // 3))} - {e.value}):
                pool["threshold"].append((f"{e.key}: {e.value} -> {v}", _replace_at(kb, i, replace(e, value=v))))
        if isinstance(e, (ir.Rule, ir.Recovery)):
            pool["delete_rule"].append((f"delete {e.key}", ents[:i] + ents[i + 1 :]))
        if isinstance(e, ir.Monitor):
            keep = [x for x in ents if x is not e and not (isinstance(x, ir.Recovery) and x.monitor == e.name)]
            pool["delete_monitor"].append((f"delete {e.key}", keep))
        for where, lits, rebuild in _literal_sites(e):
            for j, l in enumerate(lits):
                if isinstance(l, ir.Cmp):
                    new_lits = lits[:j] + (ir.Cmp(NEGATE[l.op], l.left, l.right),) + lits[j + 1 :]
                    pool["invert_comparison"].append((f"{e.key}{where}: {l.dsl()} -> {NEGATE[l.op]}", _replace_at(kb, i, rebuild(new_lits))))
    for a in range(len(rules)):
        for b in range(a + 1, len(rules)):
            (i, x), (j, y) = rules[a], rules[b]
            if x.priority != y.priority:
                new = list(ents)
                new[i], new[j] = replace(x, priority=y.priority), replace(y, priority=x.priority)
                pool["swap_priority"].append((f"swap {x.key} ({x.priority}) and {y.key} ({y.priority})", new))
    return pool


def _literal_sites(e):
    if isinstance(e, (ir.Rule, ir.Recovery)):
        yield "", e.guard, lambda lits, e=e: replace(e, guard=lits)
    elif isinstance(e, ir.Monitor):
        yield "", e.trigger, lambda lits, e=e: replace(e, trigger=lits)
    elif isinstance(e, ir.Relation) and e.kind in ("field", "ground", "pred"):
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
