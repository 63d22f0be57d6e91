"""Why-not explanations: for each higher-ranked candidate that did not fire, every literal
that blocked it, in source order, with the bindings and values that made it fail.

A candidate's body is walked as its author wrote it: the monitor trigger of a recovery
rule, then the rule's guard, then the operator's precondition (each in source order),
then the task-step gate. A literal whose variables are not bound yet waits for the
positive literal that binds them (the grounder does the same). A literal that empties
the set of bindings is reported and skipped, so the walk goes on and finds every
failing literal, not just the first one clingo's evaluation order meets. Threshold names
are kept (``N >= patience`` shows ``5 >= patience (6)``).

Kept apart from :mod:`kintsugi.engine`: the engine calls :func:`why_not` with its compiled
program and solved model, and nothing here runs on a rollout's hot path unless asked for.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Protocol

import clingo

from . import ir
from .checker import Checked
from .compiler import Candidate, Program
from .matching import Model, aggregate, evaluate, filter_literal, ground_atom, literal_vars, unify_args
from .proof import Failure, Prover, WhyNot


class Compiled(Protocol):
    """What an explanation reads of an engine (:class:`kintsugi.engine.Engine` is one)."""

    checked: Checked
    program: Program
    #: predicate name -> entry key, of L0 fields (read through ``prev``) and of every predicate
    field_keys: dict[str, str]
    derived_keys: dict[str, str]

Sub = dict[str, clingo.Symbol]
#: distinct ground instances shown per failing literal
SHOW = 3
#: bindings kept while walking a body (beyond this the walk keeps the first ones)
FRONTIER_LIMIT = 5000


@dataclass(frozen=True)
class Part:
    """One literal to check: ``lit`` as written, ``run`` with thresholds replaced by values."""

    where: str
    lit: ir.Literal
    run: ir.Literal
    key: str


@dataclass(frozen=True)
class Binding:
    sub: tuple[tuple[str, clingo.Symbol], ...]
    #: ground positive atoms met so far, with the variables each one bound
    seen: tuple[tuple[frozenset, str], ...] = ()

    def as_dict(self) -> Sub:
        return dict(self.sub)


# ------------------------------------------------------------------ values as text


def value_text(sym: clingo.Symbol | None) -> str:
    return "?" if sym is None else str(sym)


def term_with_values(t: ir.Term, sub: Sub, thresholds: dict[str, int], top: bool = True, model: Model | None = None) -> str:
    """A term with its variables and thresholds replaced by their values.

    A threshold alone shows its name (``patience (6)``); an expression shows the
    substituted expression and its value (``(21 - 2 = 19)``)."""
    if isinstance(t, ir.Var):
        return "_" if t.anonymous else value_text(sub.get(t.name)) if t.name in sub else t.name
    if isinstance(t, ir.Const) and t.name in thresholds:
        return f"{t.name} ({thresholds[t.name]})" if top else str(thresholds[t.name])
    if isinstance(t, (ir.Const, ir.Int, ir.Str)):
        return t.dsl()
    if isinstance(t, ir.Aggregate):
        v = aggregate(_thr_term(t, thresholds), model, sub) if model is not None else None  # type: ignore[arg-type]
        return f"{t.dsl()} (= {value_text(v)})"
    if isinstance(t, ir.Func):
        return f"{t.name}({', '.join(term_with_values(a, sub, thresholds, False) for a in t.args)})"
    if isinstance(t, ir.Neg):
        inner = term_with_values(t.term, sub, thresholds, False)
        text = f"-{inner}"
    else:
        assert isinstance(t, ir.BinOp)
        text = f"{term_with_values(t.left, sub, thresholds, False)} {t.op} {term_with_values(t.right, sub, thresholds, False)}"
    if not top:
        return f"({text})"
    v = evaluate(_thr_term(t, thresholds), sub)
    return f"({text} = {value_text(v)})" if v is not None else f"({text})"


def _thr_term(t: ir.Term, thresholds: dict[str, int]) -> ir.Term:
    return ir.substitute(t, {("const", n): ir.Int(v) for n, v in thresholds.items()})


def atom_with_values(a: ir.Atom, sub: Sub, thresholds: dict[str, int]) -> str:
    if not a.args:
        return a.pred
    return f"{a.pred}({', '.join(term_with_values(x, sub, thresholds, False) for x in a.args)})"


def lit_with_values(l: ir.Literal, sub: Sub, thresholds: dict[str, int], model: Model | None = None) -> str:
    if isinstance(l, ir.AtomLit):
        return ("not " if l.negated else "") + ("prev " if l.prev else "") + atom_with_values(l.atom, sub, thresholds)
    if isinstance(l, ir.Cmp):
        return f"{term_with_values(l.left, sub, thresholds, True, model)} {l.op} {term_with_values(l.right, sub, thresholds, True, model)}"
    return l.dsl()


# ------------------------------------------------------------------ walking a body


def parts_of(where: str, body: Iterable[ir.Literal], key: str, thresholds: dict[str, int], pred_key=None) -> list[Part]:
    thr = {("const", n): ir.Int(v) for n, v in thresholds.items()}
    out = []
    for l in body:
        if isinstance(l, ir.TrueLit):
            continue
        k = key
        if pred_key is not None and isinstance(l, ir.AtomLit):
            k = pred_key(l) or key
        out.append(Part(where, l, ir.substitute_lit(l, thr), k))
    return out


def walk(parts: list[Part], model: Model, thresholds: dict[str, int], seed: Sub | None = None, at_failure: list | None = None) -> tuple[list[Failure], list[Binding]]:
    """Check ``parts`` in order; return every failing literal and the bindings that survive.

    ``at_failure`` (optional) receives ``(part, bindings)`` for each reported failure: the
    bindings that reached the failing literal (the drill-down recurses on them)."""
    frontier = [Binding(tuple(sorted((seed or {}).items())))]
    bound: set[str] = set(seed or {})
    lost: set[str] = set()  # variables whose binding literal failed
    failures: list[Failure] = []
    reported: set = set()
    positives_left = sum(1 for p in parts if _positive(p.run))
    pending: list[Part] = []

    def ready(p: Part) -> bool:
        l = p.run
        if isinstance(l, ir.Cmp):
            if any(isinstance(s, ir.Aggregate) for s in (l.left, l.right)) and positives_left:
                return False
            if l.op == "=":
                for a, b in ((l.left, l.right), (l.right, l.left)):
                    if isinstance(a, ir.Var) and not a.anonymous and _side_vars(b) <= bound:
                        return True
        return literal_vars(l) <= bound

    def apply(p: Part) -> None:
        nonlocal frontier
        l = p.run
        if literal_vars(l) & lost:
            return  # depends on a binding that already failed: nothing to check
        if _positive(l):
            nxt = _extend(l, model, frontier)
        else:
            nxt = []
            for b in frontier:
                nxt.extend(Binding(tuple(sorted(s.items())), b.seen) for s in filter_literal(l, model, b.as_dict()))
        if nxt:
            frontier = nxt[:FRONTIER_LIMIT]
            bound.update(literal_vars(l))
            return
        f = _failure(p, frontier, model, thresholds)
        if (p.run, f.text) not in reported:  # the same literal failing again adds nothing
            reported.add((p.run, f.text))
            failures.append(f)
            if at_failure is not None:
                at_failure.append((p, frontier[:SHOW]))
        if _positive(l) or (isinstance(l, ir.Cmp) and l.op == "="):
            lost.update(literal_vars(l) - bound)

    def flush() -> None:
        progress = True
        while progress:
            progress = False
            for p in list(pending):
                if ready(p):
                    pending.remove(p)
                    apply(p)
                    progress = True

    for p in parts:
        if _positive(p.run):
            positives_left -= 1
            apply(p)
            flush()
        elif ready(p):
            apply(p)
            flush()
        else:
            pending.append(p)
    flush()
    for p in pending:  # never became ready: evaluate as written
        apply(p)
    return failures, frontier


def _positive(l: ir.Literal) -> bool:
    return isinstance(l, ir.AtomLit) and not l.negated


def _side_vars(t: ir.Term) -> set[str]:
    if isinstance(t, ir.Aggregate):
        return set()
    return {v.name for v in ir.term_vars(t) if not v.anonymous}


def _extend(l: ir.AtomLit, model: Model, frontier: list[Binding]) -> list[Binding]:
    out: list[Binding] = []
    cands = model.lookup(l.atom.pred, l.atom.arity, l.prev)
    new = frozenset(literal_vars(l))
    for b in frontier:
        sub = b.as_dict()
        g = ground_atom(l.atom, sub) if not any(ir.has_anonymous(a) for a in l.atom.args) else None
        if g is not None:
            if model.holds(clingo.Function("prev", [g]) if l.prev else g):
                out.append(Binding(b.sub, b.seen + ((new, _prefix(l) + str(g)),)))
            continue
        for sym in cands:
            r = unify_args(l.atom.args, model.args(sym), sub)
            if r is not None:
                out.append(Binding(tuple(sorted(r.items())), b.seen + ((new, _prefix(l) + str(sym)),)))
                if len(out) > FRONTIER_LIMIT:
                    return out
    return out


def _prefix(l: ir.AtomLit) -> str:
    return "prev " if l.prev else ""


def _failure(p: Part, frontier: list[Binding], model: Model, thresholds: dict[str, int]) -> Failure:
    l = p.lit
    lv = literal_vars(p.run)
    rows: list[tuple[list[str], str]] = []
    for b in frontier:
        sub = b.as_dict()
        ctx = list(dict.fromkeys(text for vs, text in b.seen if vs & lv))
        if isinstance(l, ir.AtomLit) and not l.negated:
            shown = lit_with_values(l, sub, thresholds)
            if shown == l.dsl():
                d = "does not hold" if not l.atom.args else "no matching atom"
            else:
                d = f"no atom {shown}" if _side_vars_atom(l) <= set(sub) else f"no atom matches {shown}"
        elif isinstance(l, ir.AtomLit):
            d = f"{lit_with_values(ir.AtomLit(l.atom, False, l.prev), sub, thresholds)} holds"
        else:
            d = f"{lit_with_values(l, sub, thresholds, model)} fails"
        if (ctx, d) not in rows:
            rows.append((ctx, d))
    # the context atoms every binding shares are said once, before the ones that differ
    common = [a for a in rows[0][0] if all(a in c for c, _ in rows[1:])] if len(rows) > 1 else []
    details = []
    for ctx, d in rows:
        rest = [a for a in ctx if a not in common]
        details.append(f"{', '.join(rest)}: {d}" if rest else d)
    more = len(details) - SHOW
    text = "; ".join(details[:SHOW]) + (f"; and {more} more" if more > 0 else "")
    if common:
        text = f"given {', '.join(common)}; {text}"
    kind = "compare" if isinstance(l, ir.Cmp) else ("holds" if l.negated else "absent")  # type: ignore[union-attr]
    return Failure(p.where, l.dsl(), p.key, text, kind)


def _side_vars_atom(l: ir.AtomLit) -> set[str]:
    return {v.name for v in ir.term_vars_many(l.atom.args) if not v.anonymous} | ({"_"} if any(ir.has_anonymous(a) for a in l.atom.args) else set())


# ------------------------------------------------------------------ candidates


class Explainer:
    """Builds the parts of each candidate from the KB as written (not the compiled clauses)."""

    def __init__(self, engine: Compiled, model: Model):
        self.e = engine
        self.c = engine.checked
        self.model = model
        self.thr = dict(self.c.thresholds)
        self.monitor_names = {i: n for n, i in engine.program.monitor_ids.items()}

    def pred_key(self, l: ir.AtomLit) -> str | None:
        if l.prev:
            return self.e.field_keys.get(l.atom.pred)
        return self.e.derived_keys.get(l.atom.pred)

    def parts(self, where: str, body, key: str) -> list[Part]:
        return parts_of(where, body, key, self.thr, self.pred_key)

    def pre_parts(self, action: ir.Action, taken: set[str]) -> list[Part]:
        op = self.c.operators.get(action.name)
        if op is None or not op.pre:
            return []
        sub: dict = {p.var: a for p, a in zip(op.params, action.args)}
        local = {v for lit in op.pre for v in literal_vars(lit)} - set(sub)
        for v in sorted(local):
            if v in taken:  # rename apart only where the names collide
                k = 2
                while f"{v}{k}" in taken or f"{v}{k}" in local:
                    k += 1
                sub[v] = ir.Var(f"{v}{k}")
        return self.parts(f"precondition of operator {op.name}", ir.substitute_body(op.pre, sub), op.key)

    def candidate(self, cand: Candidate) -> list[Failure]:
        c = self.c
        out: list[Failure] = []
        if cand.kind in ("rule", "recovery"):
            entry = c.rules.get(cand.name) if cand.kind == "rule" else c.recoveries.get(cand.name)
            assert entry is not None
            if cand.kind == "recovery":
                out += self.monitor(entry.monitor)  # type: ignore[union-attr]
            guard = self.parts("guard", entry.guard, entry.key)
            taken = {v for p in guard for v in literal_vars(p.lit)}
            fails, frontier = walk(guard + self.pre_parts(entry.action, taken), self.model, self.thr)
            out += fails
            if cand.kind == "rule" and c.gated.get(cand.name):
                out += self.gates(cand.name)
        elif cand.kind == "monitor":
            m = c.monitors[cand.name]
            trig = self.parts("trigger", m.trigger, m.key)
            if m.recover_action is not None:
                taken = {v for p in trig for v in literal_vars(p.lit)}
                fails, _ = walk(trig + self.pre_parts(m.recover_action, taken), self.model, self.thr)
                out += fails
            else:
                out += walk(trig, self.model, self.thr)[0]
                target = next((x for x in self.e.program.candidates if x.name == m.recover_rule and x.kind != "monitor"), None)
                if target is not None and not self._fired(target):
                    inner = self.candidate(target)
                    out.append(Failure("recovery target", m.recover_rule or "", target.key, f"{m.recover_rule} does not fire", "target"))
                    out += [Failure(f"{m.recover_rule}: {f.where}", f.literal, f.key, f.text, f.kind) for f in inner]
            out += self.suppressed(cand.name)
        elif cand.kind == "step":
            out += self.step(cand)
        return out

    def _fired(self, cand: Candidate) -> bool:
        return any(s.arguments[0].number == cand.index for s in self.model.lookup("k_fires", 3))

    def monitor(self, name: str) -> list[Failure]:
        m = self.c.monitors[name]
        mid = self.e.program.monitor_ids[name]
        if self.model.holds(clingo.Function("k_trig", [clingo.Number(mid)])):
            return []
        fails = walk(self.parts(f"monitor {name}", m.trigger, m.key), self.model, self.thr)[0]
        return fails or [Failure(f"monitor {name}", "trigger", m.key, f"monitor {name} is not triggered", "gate")]

    def suppressed(self, name: str) -> list[Failure]:
        m = self.c.monitors[name]
        mid = self.e.program.monitor_ids[name]
        if not self.model.holds(clingo.Function("k_supp", [clingo.Number(mid)])):
            return []
        fired = [x.name for x in self.e.program.candidates if x.name in m.protect and self._fired(x)]
        return [Failure("protect", ", ".join(m.protect), m.key, f"suppressed: protected {', '.join(fired) or 'rule'} fired", "gate")]

    def gates(self, rule: str) -> list[Failure]:
        steps = self.c.gated.get(rule, [])
        if any(self.model.holds(clingo.Function("k_on", [clingo.Function(t), clingo.Function(s)])) for t, s in steps):
            return []
        out = []
        for t, s in steps:
            out.append(Failure("task step", f"step {s} of task {t}", self.c.tasks[t].key, self.step_state(t, s), "gate"))
        return out

    def step_state(self, task: str, step: str) -> str:
        active = [s for s in self.model.lookup("k_task", 2) if s.arguments[0].name == task]
        if not active:
            t = self.c.tasks[task]
            fails = walk(self.parts("when", t.when, t.key), self.model, self.thr)[0]
            why = "; ".join(f"{f.literal}: {f.text}" for f in fails)
            return f"task {task} is not active" + (f" ({why})" if why else "")
        done = [s for s in self.model.lookup("k_tdone", 2) if s.arguments[0].name == task]
        if len(done) == len(active):
            return task_done_text(task)
        cur = sorted({str(s.arguments[1]) for s in self.model.lookup("k_cur", 3) if s.arguments[0].name == task})
        return f"step {step} is not current (current: {', '.join(cur) or 'none'})"

    def step(self, cand: Candidate) -> list[Failure]:
        task, step = cand.name.split(".", 1)
        t = self.c.tasks[task]
        if not self.model.holds(clingo.Function("k_on", [clingo.Function(task), clingo.Function(step)])):
            return [Failure("task step", f"step {step} of task {task}", t.key, self.step_state(task, step), "gate")]
        fails, _ = walk(self.pre_parts(cand.action, set()), self.model, self.thr)
        return fails


def task_done_text(task: str) -> str:
    """What a step's why-not says when its task's ``done`` condition holds (the search editor
    reads it: that condition's predicates are then evidence of the failure)."""
    return f"task {task} is done"


def why_not(engine: Compiled, model: Model, winner: Candidate | None, prover: Prover) -> tuple[WhyNot, ...]:
    ex = Explainer(engine, model)
    out = []
    fired_ids = {s.arguments[0].number for s in model.lookup("k_fires", 3)}
    for cand in engine.program.candidates:
        if winner is not None and not (-cand.priority, cand.order) < (-winner.priority, winner.order):
            continue
        if cand.index in fired_ids:
            continue
        failures = tuple(ex.candidate(cand))
        if not failures:  # pragma: no cover - a candidate that did not fire has a failing literal
            failures = (Failure("body", "?", cand.key, "no binding satisfies the body", "gate"),)
        first = failures[0]
        out.append(WhyNot(cand.key, cand.name, cand.priority, first.literal, first.key, f"{first.where}: {first.text}", failures))
    out.sort(key=lambda w: (-w.priority, w.key))
    return tuple(out)


def render_why_not(w: WhyNot) -> list[str]:
    lines = [f"  {w.name} (priority {w.priority})  [{w.key}]"]
    for f in w.failures or (Failure("", w.literal, w.literal_key, w.reason, ""),):
        lines.append(f"    {f.where}: {f.literal}: {f.text}  [{f.key}]")
    return lines


def render_decision(d) -> str:
    """Text form of a :class:`kintsugi.engine.Decision`."""
    out = []
    if d.status == "action":
        out.append(f"action: {d.action}")
        out.append(f"rule:   {d.rule_key} (priority {d.priority})")
        if d.calls:
            out.append("skill:  " + "; ".join(f"{d.skill} -> {c.render()}" for c in d.calls))
        if d.effects:
            out.append("expect: " + ", ".join(d.effects))
    elif d.status == "done":
        out.append("done: every active task schema reached its terminal condition")
    else:
        out.append("no action: no rule applies to this state")
    if d.trace:
        out.append("")
        out.append("proof:")
        out.append(d.trace.render())
    if d.why_not:
        out.append("")
        out.append("why not (higher-priority candidates that did not fire):" if d.status == "action" else "why not:")
        for w in d.why_not:
            out.extend(render_why_not(w))
        absent = [f for w in d.why_not for f in w.failures if f.kind == "absent" and not f.key.startswith("S0.")]
        missing = next((f.literal for f in sorted(absent, key=lambda f: not f.key.startswith("L1."))), None)
        if missing:
            out.append(f"  (why an atom is missing: --explain '{missing}')")
    also = [f for f in d.fired if d.status == "action" and (f[0], f[1]) != (d.rule_key, d.action)]
    if also:
        out.append("")
        out.append("also fired (lower priority, not chosen):")
        for k, a, p in also[:12]:
            out.append(f"  {a}  by {k} (priority {p})")
        if len(also) > 12:
            out.append(f"  ... and {len(also) - 12} more")
    return "\n".join(out)
