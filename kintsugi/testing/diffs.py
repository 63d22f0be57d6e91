"""``kbdiffs(kb)``: well-formed KBDiffs over the operation vocabulary, built from a KB's own
rules, predicates, operators, thresholds and relations; valid ones and deliberately invalid ones."""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from .. import ir
from ..checker import Checked
from ..edits import KBDiff
from .kbinfo import actions_of, checked_of, declared_domains

#: what the deliberately invalid diffs get wrong (each is a documented refusal of the applier)
INVALID_KINDS = (
    "undefined_predicate", "unsafe_variable", "syntax", "wrong_layer", "duplicate", "unknown_key",
    "threshold_out_of_bounds", "unknown_action", "unknown_precondition",
)


def _guard_atoms(checked: Checked) -> list[tuple[str, tuple[str, ...]]]:
    """Predicates a guard may use: raw facts, fields, derived relations (not the engine's own)."""
    return sorted((n, s.types) for n, s in checked.signatures.items() if s.kind != "builtin" and not n.startswith("k_"))


class _Builder:
    def __init__(self, draw, checked: Checked, domains: dict) -> None:
        self.draw, self.checked, self.domains = draw, checked, domains
        self.vars: dict[str, str] = {}

    def pick(self, xs):
        return xs[self.draw(st.integers(0, len(xs) - 1))]

    def const(self, t: str) -> str:
        v = self.pick(self.domains.get(t) or ["x"])
        return str(v)

    def literal(self, preds, negated: bool = False) -> str:
        name, types = self.pick(preds)
        args = []
        for t in types:
            bound = [v for v, vt in self.vars.items() if vt == t]
            if negated or (bound and self.draw(st.booleans())):
                args.append(self.pick(bound) if bound and not negated else (self.pick(bound) if bound else self.const(t)))
            elif self.draw(st.integers(0, 9)) < 2:
                args.append(self.const(t))
            else:
                v = f"V{len(self.vars)}"
                self.vars[v] = t
                args.append(v)
        return ("not " if negated else "") + (f"{name}({', '.join(args)})" if args else name)

    def guard(self, preds) -> str:
        lits = [self.literal(preds) for _ in range(self.draw(st.integers(1, 2)))]
        if self.draw(st.integers(0, 3)) == 0:
            lits.append(self.literal(preds, negated=True))
        return ", ".join(lits)

    def action(self, acts) -> str:
        name, types = self.pick(acts)
        args = []
        for t in types:
            bound = [v for v, vt in self.vars.items() if vt == t]
            args.append(self.pick(bound) if bound else self.const(t))
        return f"{name}({', '.join(args)})" if args else name


def _rule_keys(checked: Checked) -> list[str]:
    return [f"L4.rule.{n}" for n in checked.rules] + [f"L5.recovery.{n}" for n in checked.recoveries]


@st.composite
def _diff(draw, checked: Checked, domains: dict, valid: bool | None) -> KBDiff:
    preds = _guard_atoms(checked)
    acts = actions_of(checked)
    rules = _rule_keys(checked)
    thresholds = [e for e in checked.kb.entries if isinstance(e, ir.Threshold)]
    relations = [e for e in checked.kb.entries if isinstance(e, ir.Relation) and e.rkind == "relation"]
    ops_with_pre = [op for op in checked.operators.values() if op.pre]
    b = _Builder(draw, checked, domains)
    n = draw(st.integers(0, 3))
    p = draw(st.integers(-5, 120))
    want_valid = draw(st.booleans()) if valid is None else valid
    if want_valid:
        kinds = ["add_rule", "modify_priority", "modify_rule_guard", "remove_rule"] if rules and acts else ["add_rule"]
        if thresholds:
            kinds.append("modify_threshold")
        if relations:
            kinds.append("add_object_fact")
        if ops_with_pre:
            kinds.append("remove_precondition")
        kind = b.pick(kinds)
        if kind == "add_rule":
            guard = b.guard(preds)
            return KBDiff(op="add_rule", layer="L4", key=f"L4.rule.P{n}", payload=f"rule P{n} priority {p} when {guard} do {b.action(acts)}.")
        if kind == "modify_priority":
            key = b.pick(rules)
            return KBDiff(op="modify_priority", layer=key[:2], key=key, payload={"priority": p})
        if kind == "modify_rule_guard":
            key = b.pick(rules)
            entry = checked.rules.get(key.split(".")[2]) or checked.recoveries.get(key.split(".")[2])
            # keep the action's variables bound: start from the rule's own guard and add to it
            base = ir.body_dsl(entry.guard) if entry.guard else ""
            extra = b.guard(preds)
            guard = f"{base}, {extra}" if base and draw(st.booleans()) else (base or extra)
            return KBDiff(op="modify_rule_guard", layer=key[:2], key=key, path="guard", payload=guard)
        if kind == "remove_rule":
            key = b.pick(rules)
            return KBDiff(op="remove_rule", layer=key[:2], key=key)
        if kind == "modify_threshold":
            t = b.pick(thresholds)
            return KBDiff(op="modify_threshold", layer="L1", key=t.key, payload={"value": draw(st.integers(t.lo, t.hi))})
        if kind == "add_object_fact":
            r = b.pick(relations)
            args = ", ".join(b.const(t) for t in r.types)
            return KBDiff(op="add_object_fact", layer="L2", key=r.key, payload=f"{r.name}({args})." if r.types else f"{r.name}.")
        op = b.pick(ops_with_pre)
        lit = b.pick(list(op.pre))
        return KBDiff(op="remove_precondition", layer="L3", key=op.key, payload=lit.dsl())
    kind = b.pick(list(INVALID_KINDS))
    if kind == "threshold_out_of_bounds" and thresholds:
        t = b.pick(thresholds)
        v = draw(st.one_of(st.integers(t.hi + 1, t.hi + 50), st.integers(t.lo - 50, t.lo - 1)))
        return KBDiff(op="modify_threshold", layer="L1", key=t.key, payload={"value": v})
    if kind == "unknown_precondition" and ops_with_pre:
        op = b.pick(ops_with_pre)
        return KBDiff(op="remove_precondition", layer="L3", key=op.key, payload="nope_never(X)")
    if kind == "unknown_key" or (kind == "duplicate" and not rules):
        return KBDiff(op="modify_priority", layer="L4", key="L4.rule.NoSuchRule", payload={"priority": p})
    if kind == "duplicate":
        key = b.pick([k for k in rules if k.startswith("L4.")] or rules)
        name = key.split(".")[2]
        return KBDiff(op="add_rule", layer="L4", key=f"L4.rule.{name}", payload=f"rule {name} priority {p} when {b.guard(preds)} do {b.action(acts)}.")
    guard = b.guard(preds) if preds else "true"
    action = b.action(acts) if acts else "noop"
    if kind == "undefined_predicate":
        guard = f"{guard}, nope_never(Xnope)"
    elif kind == "unsafe_variable":
        # a comparison over a variable no positive literal binds (an operator's `pre` may bind
        # the action's own parameters, so an unbound action argument is not always unsafe)
        guard = f"{guard}, Unbound > {n}"
    elif kind == "unknown_action":
        action = "no_such_action(1)"
    text = f"rule P{n} priority {p} when {guard} do {action}."
    if kind == "syntax":
        text = text[: draw(st.integers(len(text) // 2, len(text) - 2))]
    layer = "L2" if kind == "wrong_layer" else "L4"
    return KBDiff(op="add_rule", layer=layer, key=f"L4.rule.P{n}", payload=text)


def kbdiffs(kb: Any, *, valid: bool | None = None, domains: dict | None = None) -> st.SearchStrategy[KBDiff]:
    """KBDiffs over ``kb``'s own vocabulary.

    ``valid=True``: diffs built to pass the applier (new rules whose guards bind their action's
    variables, priorities of existing rules, guards extending the rule's own, removals,
    thresholds within bounds, relation facts from the declared domains, removing a
    precondition as written); the checker may still refuse some (removing a rule that a task
    step names, a guard whose new literal's variable types clash), which is what the
    type-preservation property is about. ``valid=False``: deliberately invalid diffs, one of
    :data:`INVALID_KINDS` (undefined predicate, unsafe variable, truncated text, wrong layer,
    duplicate name, unknown key, threshold out of bounds, unknown action, unknown
    precondition); the applier must refuse every one. ``None`` draws both."""
    checked = checked_of(kb)
    doms = declared_domains(checked)
    doms.update(domains or {})
    return _diff(checked, doms, valid)
