"""A paper-readable export of a KB, grouped by layer (S0, L0-L7)."""

from __future__ import annotations

from kintsugi import ir

LAYER_TITLES = {
    "S0": "S0 source: what the adapter exposes",
    "L0": "L0 grounding: belief state from observations",
    "L1": "L1 predicates and thresholds",
    "L2": "L2 ontology: types, objects, relations, affordances",
    "L3": "L3 operators and skill bindings",
    "L4": "L4 policy rules",
    "L5": "L5 monitors and recovery",
    "L6": "L6 experience: provenance annotations",
    "L7": "L7 goals: task schemas",
}


def export_markdown(kb: ir.KB) -> str:
    out = [f"# KB `{kb.name}`", "", f"{len(kb.entries)} entries.", ""]
    by_layer: dict[str, list] = {}
    for e in kb.entries:
        by_layer.setdefault(e.layer, []).append(e)
    prov = [e for e in kb.entries if getattr(e, "annotations", ())]
    for layer in ir.LAYERS:
        if layer == "L6":
            if prov:
                out += [f"## {LAYER_TITLES['L6']}", ""]
                out += [f"- `{e.key}`: " + "; ".join(a.dsl() for a in e.annotations) for e in prov]
                out.append("")
            continue
        entries = by_layer.get(layer, [])
        if not entries:
            continue
        out += [f"## {LAYER_TITLES[layer]}", "", f"{len(entries)} entries.", ""]
        if layer == "L4":
            out += ["| priority | rule | when | do |", "|---:|---|---|---|"]
            for r in sorted(entries, key=lambda r: -r.priority):
                out.append(f"| {r.priority} | `{r.name}` | `{ir.body_dsl(r.guard) or 'true'}` | `{r.action.dsl()}` |")
            out.append("")
            continue
        out.append("```")
        out += [e.dsl() for e in entries]
        out += ["```", ""]
    return "\n".join(out)
