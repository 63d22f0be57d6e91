"""Compile a checked KB into an answer-set program with a source map.

Every generated clause is a :class:`CClause` (an IR head and body plus the entry key
and DSL span it came from). The same clauses are rendered as ASP text for clingo and
walked in Python to build proofs, so a proof node always names its KB entry.

Internal predicates start with ``k_``:

* ``k_fires(I, Action, SkillArgs)`` candidate ``I`` (a rule, recovery rule, monitor or
  task step) proposes ``Action`` executed through its skill with ``SkillArgs``;
* ``k_trig(M)`` monitor ``M`` triggered; ``k_supp(M)`` a protected rule fired;
* ``k_task(T, Args)``, ``k_tdone(T, Args)``, ``k_sdone(T, S, Args)``, ``k_cur(T, S, Args)``
  and ``k_on(T, S)`` for L7 task schemas;
* ``k_efail(Op, I, Args)`` the previous decision was operator ``Op`` with ``Args`` and its
  ``I``-th effect literal does not hold in this state (``k_eok`` is the existential helper
  for effects with variables bound by ``pre``); ``failed_effect(Op)`` is the builtin
  predicate monitors read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import ir
from .checker import Checked
from .errors import Span

NONE = ir.Const("k_none")


@dataclass(frozen=True)
class CClause:
    head: ir.Atom
    body: tuple[ir.Literal, ...]
    key: str
    span: Span
    role: str  # relation | fires | trigger | suppress | task | stepdone | current | on | done | rank | select | template
    #: rendered into the ASP program (False for rule clauses replaced by a rules-as-data template)
    emit: bool = True
    #: part of the logical program the prover walks (False for templates and their tables)
    logical: bool = True

    def asp(self) -> str:
        if not self.body:
            return f"{asp_atom(self.head)}."
        return f"{asp_atom(self.head)} :- {', '.join(asp_lit(l) for l in self.body)}."


@dataclass(frozen=True)
class Candidate:
    """One way the KB can propose an action."""

    index: int
    key: str
    name: str
    kind: str  # rule | recovery | monitor | step
    priority: int
    order: int
    action: ir.Action
    operator: str | None
    skill: str
    span: Span
    clauses: tuple[int, ...] = ()  # indices into Program.clauses with head k_fires(index, ...)


@dataclass
class Program:
    checked: Checked
    clauses: list[CClause] = field(default_factory=list)
    candidates: list[Candidate] = field(default_factory=list)
    monitor_ids: dict[str, int] = field(default_factory=dict)

    @property
    def fields(self) -> list[str]:
        return self.checked.fields

    def asp(self, annotate: bool = True) -> str:
        out = []
        last = None
        for c in self.clauses:
            if not c.emit:
                continue
            if annotate and c.key != last:
                where = f"  {c.span}" if c.span.line else ""
                out.append(f"% {c.key}{where}")
                last = c.key
            out.append(c.asp())
        return "\n".join(out) + "\n"


# ------------------------------------------------------------------ ASP text


def asp_term(t: ir.Term) -> str:
    if isinstance(t, ir.Var):
        return t.name
    if isinstance(t, ir.Int):
        return str(t.value) if t.value >= 0 else f"({t.value})"
    if isinstance(t, ir.Str):
        return ir.quote(t.value)
    if isinstance(t, ir.Const):
        return t.name
    if isinstance(t, ir.Func):
        return f"{t.name}({','.join(asp_term(a) for a in t.args)})"
    if isinstance(t, ir.BinOp):
        return f"({asp_term(t.left)}{t.op}{asp_term(t.right)})"
    if isinstance(t, ir.Neg):
        return f"-({asp_term(t.term)})"
    if isinstance(t, ir.Aggregate):
        elems = ",".join(asp_term(x) for x in t.terms)
        body = ",".join(asp_lit(l) for l in t.body)
        return f"#{t.fn}{{{elems}:{body}}}"
    raise TypeError(t)


def asp_atom(a: ir.Atom) -> str:
    if not a.args:
        return a.pred
    return f"{a.pred}({','.join(asp_term(x) for x in a.args)})"


def asp_lit(l: ir.Literal) -> str:
    if isinstance(l, ir.AtomLit):
        inner = asp_atom(l.atom)
        if l.prev:
            inner = f"prev({inner})"
        return f"not {inner}" if l.negated else inner
    if isinstance(l, ir.Cmp):
        return f"{asp_term(l.left)}{l.op}{asp_term(l.right)}"
    return "#true"


# ------------------------------------------------------------------ helpers


def args_term(args: tuple[ir.Term, ...]) -> ir.Term:
    return ir.Func("k_args", tuple(args)) if args else NONE


def action_term(a: ir.Action) -> ir.Term:
    return ir.Func(a.name, a.args) if a.args else ir.Const(a.name)


def _lit(pred: str, *args: ir.Term, negated: bool = False) -> ir.AtomLit:
    return ir.AtomLit(ir.Atom(pred, tuple(args)), negated=negated)


class Compiler:
    def __init__(self, checked: Checked):
        self.c = checked
        self.prog = Program(checked)
        self.thr = {("const", n): ir.Int(v) for n, v in checked.thresholds.items()}
        self.order = {e.key: i for i, e in enumerate(checked.kb.entries)}
        self.rule_cands: dict[str, list[int]] = {}

    def add(self, head: ir.Atom, body, key: str, span: Span, role: str) -> int:
        head = ir.substitute_atom(head, self.thr)
        body = tuple(l for l in ir.substitute_body(tuple(body), self.thr) if not isinstance(l, ir.TrueLit))
        self.prog.clauses.append(CClause(head, body, key, span, role))
        return len(self.prog.clauses) - 1

    def inline_action(self, action: ir.Action, tag: str) -> tuple[list[ir.Literal], ir.Term, str | None, str]:
        """Operator preconditions (renamed apart) and skill arguments for an action."""
        op = self.c.operators.get(action.name)
        if op is None:
            return [], args_term(action.args), None, action.name
        sub: dict = {p.var: a for p, a in zip(op.params, action.args)}
        local = {v.name for lit in op.pre for v in _lit_vars(lit)} - set(sub)
        for v in sorted(local):
            sub[v] = ir.Var(f"K{tag}_{v}")
        pre = list(ir.substitute_body(op.pre, sub))
        skill_args = tuple(ir.substitute(a, sub) for a in op.skill_args)
        return pre, args_term(skill_args), op.name, op.skill

    def candidate(self, entry, name: str, kind: str, priority: int, action: ir.Action, bodies: list[list[ir.Literal]], span: Span, order_key: str) -> int:
        index = len(self.prog.candidates)
        pre, skill_args, op, skill = self.inline_action(action, str(index))
        head = ir.Atom("k_fires", (ir.Int(index), action_term(action), skill_args))
        clause_ids = tuple(self.add(head, body + pre, entry.key, span, "fires") for body in bodies)
        self.prog.candidates.append(
            Candidate(index, entry.key, name, kind, priority, self.order[order_key], action, op, skill, span, clause_ids)
        )
        return index

    def run(self) -> Program:
        c = self.c
        for e in c.kb.entries:
            if isinstance(e, ir.Relation):
                for cl in e.clauses:
                    self.add(cl.head, cl.body, e.key, cl.span, "relation")
        self.effects()
        # rules (gated by task steps when a step names them)
        for r in c.rules.values():
            gates = c.gated.get(r.name)
            bodies = [list(r.guard) + [_lit("k_on", ir.Const(t), ir.Const(s))] for t, s in gates] if gates else [list(r.guard)]
            self.rule_cands[r.name] = [self.candidate(r, r.name, "rule", r.priority, r.action, bodies, r.span, r.key)]
        # monitors
        for i, (name, m) in enumerate(c.monitors.items()):
            self.prog.monitor_ids[name] = i
            self.add(ir.Atom("k_trig", (ir.Int(i),)), m.trigger, m.key, m.span, "trigger")
        for rec in c.recoveries.values():
            mid = self.prog.monitor_ids[rec.monitor]
            body = [_lit("k_trig", ir.Int(mid))] + list(rec.guard)
            self.rule_cands[rec.name] = [self.candidate(rec, rec.name, "recovery", rec.priority, rec.action, [body], rec.span, rec.key)]
        # protected scopes (after the recovery rules: a scope may name a recovery rule)
        for name, m in c.monitors.items():
            mid = self.prog.monitor_ids[name]
            for pname in m.protect:
                for cand in self.rule_cands.get(pname, []):
                    self.add(
                        ir.Atom("k_supp", (ir.Int(mid),)),
                        [_lit("k_fires", ir.Int(cand), ir.Var("_"), ir.Var("_"))],
                        m.key,
                        m.span,
                        "suppress",
                    )
        for name, m in c.monitors.items():
            mid = self.prog.monitor_ids[name]
            gate = [_lit("k_supp", ir.Int(mid), negated=True)]
            if m.recover_action is not None:
                body = [_lit("k_trig", ir.Int(mid))] + list(m.trigger) + gate
                self.candidate(m, name, "monitor", m.effective_priority, m.recover_action, [body], m.span, m.key)
            else:
                target = m.recover_rule
                for cand in self.rule_cands.get(target, []):  # type: ignore[arg-type]
                    src = self.prog.candidates[cand]
                    index = len(self.prog.candidates)
                    head = ir.Atom("k_fires", (ir.Int(index), ir.Var("A"), ir.Var("S")))
                    body = [_lit("k_trig", ir.Int(mid)), _lit("k_fires", ir.Int(cand), ir.Var("A"), ir.Var("S"))] + gate
                    cid = self.add(head, body, m.key, m.span, "fires")
                    self.prog.candidates.append(
                        Candidate(index, m.key, name, "monitor", m.effective_priority, self.order[m.key], src.action, src.operator, src.skill, m.span, (cid,))
                    )
        # tasks
        for t in c.tasks.values():
            tn = ir.Const(t.name)
            params = tuple(ir.Var(p.var) for p in t.params)
            targs = args_term(params)
            active = _lit("k_task", tn, targs)
            self.add(ir.Atom("k_task", (tn, targs)), t.when, t.key, t.span, "task")
            self.add(ir.Atom("k_tdone", (tn, targs)), [active] + list(t.done), t.key, t.span, "done")
            for s in t.steps:
                if s.until:
                    self.add(ir.Atom("k_sdone", (tn, ir.Const(s.name), targs)), [active] + list(s.until), t.key, s.span, "stepdone")
            for k, s in enumerate(t.steps):
                body = [active, _lit("k_tdone", tn, targs, negated=True)]
                body += [_lit("k_sdone", tn, ir.Const(p.name), targs) for p in t.steps[:k]]
                body.append(_lit("k_sdone", tn, ir.Const(s.name), targs, negated=True))
                self.add(ir.Atom("k_cur", (tn, ir.Const(s.name), targs)), body, t.key, s.span, "current")
                self.add(
                    ir.Atom("k_on", (tn, ir.Const(s.name))),
                    [_lit("k_cur", tn, ir.Const(s.name), ir.Var("_"))],
                    t.key,
                    s.span,
                    "on",
                )
                if s.action is not None:
                    body = [_lit("k_cur", tn, ir.Const(s.name), targs)]
                    self.candidate(t, f"{t.name}.{s.name}", "step", t.effective_priority, s.action, [body], s.span, t.key)
        self.templates()
        # the winner: candidates ranked by (priority desc, declaration order, index);
        # k_rank(I, K) gives candidate I its rank K (0 is best), k_win keeps the best fired one
        ranked = sorted(self.prog.candidates, key=lambda c: (-c.priority, c.order, c.index))
        for k, cand in enumerate(ranked):
            self.add(ir.Atom("k_rank", (ir.Int(cand.index), ir.Int(k))), (), cand.key, cand.span, "rank")
        if ranked:
            i, a, s, k = (ir.Var(n) for n in ("I", "A", "S", "K"))
            j, r = ir.Var("J"), ir.Var("R")
            best = ir.Aggregate("min", (r,), (_lit("k_fires", j, ir.Var("_"), ir.Var("_")), _lit("k_rank", j, r)))
            self.add(ir.Atom("k_best", (k,)), (ir.Cmp("=", k, best),), "engine.select", Span(), "select")
            self.add(
                ir.Atom("k_win", (i, a, s)),
                (_lit("k_best", k), _lit("k_rank", i, k), _lit("k_fires", i, a, s)),
                "engine.select",
                Span(),
                "select",
            )
        return self.prog


    # ---------------------------------------------------------- L3 effect checks
    def effects(self) -> None:
        """Check the previous decision's operator effects against this state (see module doc)."""
        for op in self.c.operators.values():
            if not op.eff:
                continue
            opc = ir.Const(op.name)
            params = tuple(ir.Var(p.var) for p in op.params)
            did = ir.AtomLit(ir.Atom("did", (action_term(ir.Action(op.name, params)),)), prev=True)
            targs = args_term(params)
            names = {p.var for p in op.params}
            for i, lit in enumerate(op.eff):
                if not isinstance(lit, ir.AtomLit):
                    continue
                head = ir.Atom("k_efail", (opc, ir.Int(i), targs))
                plain = ir.AtomLit(lit.atom)
                extra = {v.name for v in _lit_vars(plain)} - names
                if lit.negated:
                    self.add(head, [did, plain], op.key, op.span, "effect")
                elif not extra:
                    self.add(head, [did, ir.AtomLit(lit.atom, negated=True)], op.key, op.span, "effect")
                else:
                    ok = ir.Atom("k_eok", (opc, ir.Int(i), targs))
                    self.add(ok, [did, plain], op.key, op.span, "effect")
                    self.add(head, [did, ir.AtomLit(ok, negated=True)], op.key, op.span, "effect")
            self.add(
                ir.Atom("failed_effect", (opc,)),
                [_lit("k_efail", opc, ir.Var("_"), ir.Var("_"))],
                op.key,
                op.span,
                "effect",
            )

    # ---------------------------------------------------------- rules as data
    def templates(self) -> None:
        """Rules that share a body shape become one generic rule plus a table of constants.

        ``k_fires(17, act(O), k_args(O)) :- prop(O, 3), not blocked(O).`` and its siblings
        become ``k_fires(I, act(V1), k_args(V1)) :- k_tpl0(I, C1), prop(V1, C1), not blocked(V1).``
        with ``k_tpl0(17, 3).`` -- grounding cost then follows the shapes, not the rule count.
        The original clauses stay in the program's logical view for proofs and why-not."""
        groups: dict[str, list[tuple[int, CClause, list[ir.Term], CClause]]] = {}
        for ci, c in enumerate(self.prog.clauses):
            if c.role != "fires" or not isinstance(c.head.args[0], ir.Int):
                continue
            shaped = _Shape().clause(c)
            if shaped is None:
                continue
            generic, consts = shaped
            groups.setdefault(generic.asp(), []).append((ci, c, consts, generic))
        n = 0
        for _text, members in sorted(groups.items(), key=lambda kv: kv[1][0][0]):
            if len(members) < 2:
                continue
            table = f"k_tpl{n}"
            n += 1
            _ci, _c, consts, generic = members[0]
            cvars = tuple(ir.Var(f"C{i + 1}") for i in range(len(consts)))
            body = (ir.AtomLit(ir.Atom(table, (ir.Var("I"),) + cvars)),) + generic.body
            head = ir.Atom("k_fires", (ir.Var("I"),) + generic.head.args[1:])
            keys = ", ".join(m[1].key for m in members[:3]) + (f", ... ({len(members)} rules)" if len(members) > 3 else "")
            self.prog.clauses.append(CClause(head, body, f"template {table}: {keys}", Span(), "template", True, False))
            for ci, c, consts, _g in members:
                self.prog.clauses[ci] = CClause(c.head, c.body, c.key, c.span, c.role, False, True)
                row = ir.Atom(table, (c.head.args[0],) + tuple(consts))
                self.prog.clauses.append(CClause(row, (), c.key, c.span, "template", True, False))


class _Shape:
    """Abstract the constants of a clause into variables C1..Cn and rename its variables."""

    def __init__(self) -> None:
        self.consts: list[ir.Term] = []
        self.vars: dict[str, ir.Var] = {}

    def term(self, t: ir.Term) -> ir.Term:
        if isinstance(t, (ir.Int, ir.Const, ir.Str)):
            self.consts.append(t)
            return ir.Var(f"C{len(self.consts)}")
        if isinstance(t, ir.Var):
            if t.anonymous:
                return t
            if t.name not in self.vars:
                self.vars[t.name] = ir.Var(f"V{len(self.vars) + 1}")
            return self.vars[t.name]
        if isinstance(t, ir.Func):
            return ir.Func(t.name, tuple(self.term(a) for a in t.args))
        if isinstance(t, (ir.BinOp, ir.Neg)):
            return self.arith(t)
        raise _NoShape()

    def arith(self, t: ir.Term) -> ir.Term:
        """Constants inside arithmetic stay literal: clingo solves ``p(V - 2)`` for V, not ``p(V - C3)``."""
        if isinstance(t, (ir.Int, ir.Const, ir.Str)):
            return t
        if isinstance(t, ir.Var):
            return self.term(t)
        if isinstance(t, ir.Func):
            return ir.Func(t.name, tuple(self.arith(a) for a in t.args))
        if isinstance(t, ir.BinOp):
            return ir.BinOp(t.op, self.arith(t.left), self.arith(t.right))
        if isinstance(t, ir.Neg):
            return ir.Neg(self.arith(t.term))
        raise _NoShape()

    def lit(self, l: ir.Literal) -> ir.Literal:
        if isinstance(l, ir.AtomLit):
            return ir.AtomLit(ir.Atom(l.atom.pred, tuple(self.term(a) for a in l.atom.args)), l.negated, l.prev)
        if isinstance(l, ir.Cmp):
            return ir.Cmp(l.op, self.term(l.left), self.term(l.right))
        return l

    def clause(self, c: CClause) -> tuple[CClause, list[ir.Term]] | None:
        try:
            body = tuple(self.lit(l) for l in c.body)
            head = ir.Atom("k_fires", (ir.Var("I"),) + tuple(self.term(a) for a in c.head.args[1:]))
        except _NoShape:
            return None
        if not any(isinstance(l, ir.AtomLit) and not l.negated for l in body):
            return None
        return CClause(head, body, c.key, c.span, c.role), self.consts


class _NoShape(Exception):
    pass


def _lit_vars(l: ir.Literal):
    if isinstance(l, ir.AtomLit):
        yield from ir.term_vars_many(l.atom.args)
    elif isinstance(l, ir.Cmp):
        for side in (l.left, l.right):
            if isinstance(side, ir.Aggregate):
                yield from ir.term_vars_many(side.terms)
                for b in side.body:
                    yield from _lit_vars(b)
            else:
                yield from ir.term_vars(side)


def compile_kb(checked: Checked) -> Program:
    return Compiler(checked).run()
