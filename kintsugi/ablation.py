"""Layer ablation: the same KB with one layer (or named entries) emptied.

Signatures stay so the KB still type-checks; what goes is the content:

* L0 / L1 / L2 relations lose their clauses (the predicates become empty);
* L3 operators lose their effects and every precondition except the positive ones
  that bind the skill call's arguments (skills stay bound);
* L4 rules, L5 monitors and recovery rules, L7 task schemas are removed
  (rules that a task step gated then fire ungated);
* a key (``L2.relation.spatial_prior``) or a key prefix (``L2.relation.``) empties
  just those entries.
"""

from __future__ import annotations

from dataclasses import replace

from . import ir
from .errors import KintsugiError

ABLATABLE = ("L0", "L1", "L2", "L3", "L4", "L5", "L7")


def _hit(e, layer: str | None, keys: tuple[str, ...]) -> bool:
    if layer is not None and e.layer == layer:
        return True
    return any(e.key == k or (k.endswith(".") and e.key.startswith(k)) for k in keys)


def ablate(kb: ir.KB, layer: str | None = None, keys: tuple[str, ...] = ()) -> ir.KB:
    if layer is not None and layer not in ABLATABLE:
        raise KintsugiError(f"cannot ablate layer {layer}; choose one of {', '.join(ABLATABLE)}")
    out = []
    removed_behaviour = set()
    hit_any = False
    for e in kb.entries:
        if not _hit(e, layer, keys):
            out.append(e)
            continue
        hit_any = True
        if isinstance(e, ir.Relation):
            out.append(replace(e, clauses=()))
        elif isinstance(e, ir.Operator):
            # keep only the positive preconditions that bind the skill call's arguments
            params = {p.var for p in e.params}
            needed = {v.name for v in ir.term_vars_many(e.skill_args)} - params
            keep = tuple(
                l for l in e.pre
                if isinstance(l, ir.AtomLit) and not l.negated and needed & {v.name for v in ir.term_vars_many(l.atom.args)}
            )
            out.append(replace(e, pre=keep, eff=()))
        elif isinstance(e, (ir.Rule, ir.Monitor, ir.Recovery, ir.Task)):
            removed_behaviour.add(e.name)
        elif isinstance(e, ir.Threshold):
            out.append(e)
        else:
            out.append(e)
    if not hit_any:
        raise KintsugiError(f"nothing to ablate: no entry matches layer={layer} keys={list(keys)}")
    # drop references to removed rules/monitors so the rest still checks (to a fixpoint:
    # a monitor whose recovery target went takes its recovery rules with it)
    while True:
        final = []
        for e in out:
            if isinstance(e, ir.Monitor):
                if e.recover_rule in removed_behaviour:
                    removed_behaviour.add(e.name)
                    continue
                e = replace(e, protect=tuple(p for p in e.protect if p not in removed_behaviour))
            elif isinstance(e, ir.Recovery) and e.monitor in removed_behaviour:
                removed_behaviour.add(e.name)
                continue
            elif isinstance(e, ir.Task):
                steps = tuple(s for s in e.steps if s.rule not in removed_behaviour)
                if not steps:
                    continue
                e = replace(e, steps=steps)
            final.append(e)
        if len(final) == len(out):
            break
        out = final
    return kb.replace_entries(tuple(final))
