"""Why-not explanations: for each higher-ranked candidate that did not fire, the literal
that blocked it.

Kept apart from :mod:`kintsugi.engine` so the decision loop and the explanations can
change independently. The engine calls :func:`why_not` with its compiled program and the
solved model; nothing here runs on the hot path of a rollout unless asked for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import ir
from .compiler import Candidate
from .proof import Model, Prover, WhyNot, blocking_literal

if TYPE_CHECKING:  # pragma: no cover
    from .engine import Engine


def why_not(engine: "Engine", model: Model, winner: Candidate | None, prover: Prover) -> tuple[WhyNot, ...]:
    out = []
    fired_ids = {s.arguments[0].number for s in model.lookup("k_fires", 3)}
    for cand in engine.program.candidates:
        if winner is not None and not (-cand.priority, cand.order) < (-winner.priority, winner.order):
            continue
        if cand.index in fired_ids:
            continue
        reasons = []
        for ci in cand.clauses:
            clause = engine.program.clauses[ci]
            lit = blocking_literal(clause, model)
            if lit is not None:
                reasons.append(lit)
        if not reasons:
            continue
        lit = reasons[0]
        text, lkey, reason = explain(engine, model, lit, cand)
        out.append(WhyNot(cand.key, cand.name, cand.priority, text, lkey, reason))
    out.sort(key=lambda w: (-w.priority, w.key))
    return tuple(out)


def explain(engine: "Engine", model: Model, lit: ir.Literal, cand: Candidate) -> tuple[str, str, str]:
    if isinstance(lit, ir.AtomLit):
        pred = lit.atom.pred
        if pred == "k_on":
            return (f"step {lit.atom.args[1].dsl()} of task {lit.atom.args[0].dsl()}", f"L7.task.{lit.atom.args[0].dsl()}", "its task step is not current")
        if pred == "k_trig":
            mid = lit.atom.args[0].value if isinstance(lit.atom.args[0], ir.Int) else -1
            for c in engine.program.clauses:
                if c.role == "trigger" and c.head.args[0] == ir.Int(mid):
                    inner = blocking_literal(c, model)
                    if inner is not None:
                        return (inner.dsl(), c.key, "its monitor is not triggered:")
            return ("monitor trigger", cand.key, "its monitor is not triggered")
        if pred == "k_supp":
            return ("protected rule fired", cand.key, "suppressed by its protected scope")
        if pred == "k_cur":
            return (f"step {lit.atom.args[1].dsl()}", cand.key, "its task step is not current")
        if pred == "k_fires":
            return ("recovery target", cand.key, "its recovery target rule does not fire")
        key = engine.derived_keys.get(pred, cand.key)
        if lit.prev:
            key = engine.field_keys.get(pred, key)
        op = engine.checked.operators.get(cand.operator) if cand.operator else None
        entry = engine.checked.rules.get(cand.name) or engine.checked.recoveries.get(cand.name)
        in_guard = entry is not None and any(isinstance(g, ir.AtomLit) and g.atom.pred == pred and g.negated == lit.negated for g in entry.guard)
        in_pre = op is not None and any(isinstance(p, ir.AtomLit) and p.atom.pred == pred and p.negated == lit.negated for p in op.pre)
        where = f"precondition of operator {op.name}" if in_pre and op is not None and not in_guard else "guard"
        reason = f"{where}: no matching atom for" if not lit.negated else f"{where}: this atom holds, so the negation fails:"
        return (lit.dsl(), key, reason)
    return (lit.dsl(), cand.key, "comparison fails:")
