"""Checker, part 2: types, arities, safety and the per-entry checks (relations, skills,
operators, rules, monitors, tasks).

Mixed into :class:`kintsugi.checker.Checker`.
"""

from __future__ import annotations

from . import ir
from .check_tables import TEMPLATE_RE, Signature
from .errors import Span


class _Scope:
    """Variable types inside one clause/rule/operator."""

    def __init__(self) -> None:
        self.types: dict[str, str] = {}



class TypesMixin:

    @staticmethod
    def _suggest(name: str, pool) -> list[str]:
        import difflib

        pool = sorted(set(pool))
        lower: dict[str, list[str]] = {}
        for p in pool:  # case-insensitive: `do read` finds the skill READ
            lower.setdefault(p.lower(), []).append(p)
        close = difflib.get_close_matches(name.lower(), sorted(lower), n=3)
        names = [n for c in close for n in lower[c]]
        return [f"did you mean {', '.join(names)}?"] if names else []

    def _action_notes(self, name: str) -> list[str]:
        upper = [s for s in self.skills if s.lower() == name and s != name]
        if upper:
            return [f"{upper[0]} is a skill; an action names an operator: declare `operator {name} skill {upper[0]}.`"]
        return self._suggest(name, list(self.operators) + list(self.skills))

    # ------------------------------------------------------------ terms
    def term_type(self, t: ir.Term, want: str, scope: _Scope) -> None:
        """Check term ``t`` used where type ``want`` is expected, recording variable types."""
        if isinstance(t, ir.Var):
            if t.anonymous:
                return
            have = scope.types.get(t.name)
            if have is None:
                scope.types[t.name] = want
            elif not self.compatible(have, want):
                self.err(
                    "type-mismatch",
                    f"variable {t.name} is used as {have} and as {want}",
                    t.span,
                )
            else:
                scope.types[t.name] = self.narrower(have, want)
        elif isinstance(t, ir.Int):
            if want not in ("int", "any"):
                self.err("type-mismatch", f"integer {t.value} where a {want} is expected", t.span)
        elif isinstance(t, ir.Str):
            if want not in ("str", "any"):
                self.err("type-mismatch", f"string {t.dsl()} where a {want} is expected", t.span)
        elif isinstance(t, ir.Const):
            if t.name in self.thresholds:
                if want not in ("int", "any"):
                    self.err("type-mismatch", f"threshold {t.name} is an int; a {want} is expected", t.span)
            elif want in ("int", "str"):
                notes = self._suggest(t.name, self.thresholds) if want == "int" and t.name not in self.objects else []
                self.err("type-mismatch", f"constant {t.name} where an {want} is expected", t.span, notes=notes)
            elif t.name in self.objects and not self.compatible(self.objects[t.name], want):
                self.err("type-mismatch", f"object {t.name} has type {self.objects[t.name]}; a {want} is expected", t.span)
        elif isinstance(t, ir.Func):
            if want in ("int", "str"):
                self.err("type-mismatch", f"compound term {t.dsl()} where an {want} is expected", t.span)
            for a in t.args:
                self.term_type(a, "any", scope)
        elif isinstance(t, (ir.BinOp, ir.Neg)):
            if want not in ("int", "any"):
                self.err("type-mismatch", f"arithmetic {t.dsl()} where a {want} is expected", t.span)
            for sub in (t.left, t.right) if isinstance(t, ir.BinOp) else (t.term,):
                self.term_type(sub, "int", scope)
        elif isinstance(t, ir.Aggregate):
            self.err("aggregate-position", "an aggregate may only stand alone on one side of a comparison", t.span)

    def atom(self, a: ir.Atom, scope: _Scope, *, prev: bool = False, head: bool = False) -> Signature | None:
        sig = self.sigs.get(a.pred)
        if sig is None:
            pool = list(self.sigs)
            self.err("undefined-predicate", f"undefined predicate {a.pred}/{a.arity}", a.span, notes=self._suggest(a.pred, pool))
            for t in a.args:
                self.term_type(t, "any", scope)
            return None
        if len(sig.types) != a.arity:
            self.err(
                "arity-mismatch",
                f"{a.pred} takes {len(sig.types)} argument(s) ({', '.join(sig.types) or 'none'}), given {a.arity}",
                a.span,
                notes=[f"declared by {sig.key}"],
            )
            for t in a.args:
                self.term_type(t, "any", scope)
            return sig
        if prev and sig.kind not in ("field", "builtin"):
            self.err("prev-non-field", f"`prev {a.pred}` needs {a.pred} to be an L0 field (it is {sig.key})", a.span)
        for t, want in zip(a.args, sig.types):
            if head and isinstance(t, ir.Aggregate):
                self.err("aggregate-position", "aggregates cannot appear in a head", t.span)
                continue
            self.term_type(t, want, scope)
        return sig

    def literals(self, body: tuple[ir.Literal, ...], scope: _Scope) -> None:
        for lit in body:
            if isinstance(lit, ir.AtomLit):
                self.atom(lit.atom, scope, prev=lit.prev)
            elif isinstance(lit, ir.Cmp):
                aggs = [s for s in (lit.left, lit.right) if isinstance(s, ir.Aggregate)]
                if len(aggs) == 2:
                    self.err("aggregate-position", "compare an aggregate with a term, not with another aggregate", lit.span)
                for side in (lit.left, lit.right):
                    if isinstance(side, ir.Aggregate):
                        self.aggregate(side, scope)
                ordered = lit.op not in ("=", "!=")
                if ordered and any(isinstance(s, (ir.BinOp, ir.Neg, ir.Int)) or self._infer(s, scope) == "int" for s in (lit.left, lit.right)):
                    # arithmetic order; symbols of one type are ordered too (clingo's symbol order)
                    for side in (lit.left, lit.right):
                        if not isinstance(side, ir.Aggregate):
                            self.term_type(side, "int", scope)
                else:
                    left_t = self._infer(lit.left, scope)
                    right_t = self._infer(lit.right, scope)
                    for side, other in ((lit.left, right_t), (lit.right, left_t)):
                        if not isinstance(side, ir.Aggregate):
                            self.term_type(side, other, scope)

    def aggregate(self, agg: ir.Aggregate, scope: _Scope) -> None:
        inner = _Scope()
        inner.types = dict(scope.types)
        self.literals(agg.body, inner)
        for t in agg.terms:
            self.term_type(t, "int" if agg.fn in ("sum",) and t is agg.terms[0] else "any", inner)
        # variables shared with the outer scope keep their (refined) types
        for v in list(scope.types):
            scope.types[v] = inner.types.get(v, scope.types[v])
        bound = set()
        for lit in agg.body:
            if isinstance(lit, ir.AtomLit) and not lit.negated:
                bound |= _binding_vars(lit.atom, self.thresholds)
        self.safety_of(agg.body, set(scope.types) | bound, "aggregate", agg.span, local=True)
        for t in agg.terms:
            for v in ir.term_vars(t):
                if v.name not in bound and v.name not in scope.types:
                    self.err("unsafe-variable", f"variable {v.name} of the aggregate is not bound by its body", v.span)

    def _infer(self, t: ir.Term, scope: _Scope) -> str:
        if isinstance(t, ir.Var):
            return scope.types.get(t.name, "any")
        if isinstance(t, ir.Aggregate):
            return "int" if t.fn in ("count", "sum") else "any"
        if isinstance(t, (ir.Int, ir.BinOp, ir.Neg)):
            return "int"
        if isinstance(t, ir.Str):
            return "str"
        if isinstance(t, ir.Const):
            if t.name in self.thresholds:
                return "int"
            return self.objects.get(t.name, "any")
        return "any"

    # ------------------------------------------------------------ safety
    def safety_of(
        self,
        body: tuple[ir.Literal, ...],
        bound_outside: set[str],
        what: str,
        span: Span | None,
        *,
        extra: list[tuple[str, ir.Var]] = (),  # type: ignore[assignment]
        local: bool = False,
    ) -> set[str]:
        """Report unsafe variables; return the set of variables the body binds."""
        bound = set(bound_outside)
        for lit in body:
            if isinstance(lit, ir.AtomLit) and not lit.negated:
                bound |= _binding_vars(lit.atom, self.thresholds)
            elif isinstance(lit, ir.Cmp) and isinstance(lit.right, ir.Aggregate) and isinstance(lit.left, ir.Var) and lit.op == "=":
                bound.add(lit.left.name)
            elif isinstance(lit, ir.Cmp) and isinstance(lit.left, ir.Aggregate) and isinstance(lit.right, ir.Var) and lit.op == "=":
                bound.add(lit.right.name)
        # assignments V = expr bind V once expr is bound (iterate to a fixpoint)
        changed = True
        while changed:
            changed = False
            for lit in body:
                if isinstance(lit, ir.Cmp) and lit.op == "=":
                    for var_side, expr in ((lit.left, lit.right), (lit.right, lit.left)):
                        if (
                            isinstance(var_side, ir.Var)
                            and not var_side.anonymous
                            and var_side.name not in bound
                            and not isinstance(expr, ir.Aggregate)
                            and all(v.name in bound for v in ir.term_vars(expr))
                        ):
                            bound.add(var_side.name)
                            changed = True
        for lit in body:
            if isinstance(lit, ir.AtomLit) and not lit.negated:
                for v in _atom_vars(lit.atom):
                    if v.name not in bound:
                        self.err(
                            "unsafe-variable",
                            f"variable {v.name} occurs only in arithmetic that cannot be solved for it "
                            "(a positive literal binds V in V + c, V - c, c * V, -V); bind it in another literal",
                            v.span,
                        )
            if isinstance(lit, ir.AtomLit) and lit.negated:
                for v in _atom_vars(lit.atom):
                    if v.name not in bound:
                        self.err(
                            "unsafe-variable",
                            f"variable {v.name} occurs only under `not`; bind it in a positive literal first",
                            v.span,
                        )
            elif isinstance(lit, ir.Cmp):
                for side in (lit.left, lit.right):
                    if isinstance(side, ir.Aggregate):
                        for v in _agg_global_vars(side):
                            if v.name not in bound and v.name not in bound_outside:
                                pass  # aggregate-local variables are checked by aggregate()
                        continue
                    for v in ir.term_vars(side):
                        if v.name not in bound:
                            self.err(
                                "unsafe-variable",
                                f"variable {v.name} in a comparison is not bound by a positive literal",
                                v.span,
                            )
                    if isinstance(side, ir.Var) and side.anonymous:
                        self.err("unsafe-variable", "`_` cannot be compared", side.span)
        for where, v in extra:
            if v.name not in bound:
                self.err("unsafe-variable", f"variable {v.name} in the {where} is not bound by a positive literal", v.span)
        return bound

    # ------------------------------------------------------------ entries
    def check_relation(self, e: ir.Relation) -> None:
        for t in e.types:
            self.type_known(t, e.span)
        for c in e.clauses:
            scope = _Scope()
            if c.head.pred != e.name:
                self.err(
                    "head-mismatch",
                    f"a clause of {e.kind} {e.name} must have head {e.name}(...), not {c.head.pred}",
                    c.head.span,
                )
            else:
                self.atom(c.head, scope, head=True)
            self.literals(c.body, scope)
            if e.kind in ("relation", "affordance"):
                if c.body or not all(ir.is_ground(a) for a in c.head.args):
                    self.err("non-ground-fact", f"L2 {e.kind} {e.name} holds ground facts only", c.span)
                    continue
            head_vars = [("head", v) for v in ir.term_vars_many(c.head.args)]
            anon = [a for a in c.head.args if isinstance(a, ir.Var) and a.anonymous]
            for a in anon:
                self.err("unsafe-variable", "`_` cannot appear in a head", a.span)
            self.safety_of(c.body, set(), "clause", c.span, extra=head_vars)

    def check_params(self, params: tuple[ir.Param, ...], scope: _Scope) -> None:
        seen = set()
        for p in params:
            if p.var in seen:
                self.err("duplicate-key", f"parameter {p.var} is declared twice", p.span)
            seen.add(p.var)
            if self.type_known(p.type, p.span):
                scope.types[p.var] = p.type

    def check_skill(self, e: ir.Skill) -> None:
        scope = _Scope()
        self.check_params(e.params, scope)
        names = {p.var for p in e.params}
        for call in e.calls:
            prim = self.primitives.get(call.name)
            if prim is None:
                self.err("unknown-primitive", f"skill {e.name} calls undeclared primitive {call.name}", call.span, notes=self._suggest(call.name, self.primitives))
                continue
            if len(prim.types) != len(call.args):
                self.err(
                    "skill-arity",
                    f"primitive {call.name} takes {len(prim.types)} argument(s), given {len(call.args)}",
                    call.span,
                )
                continue
            for arg, want in zip(call.args, prim.types):
                if isinstance(arg, ir.Str):
                    for m in TEMPLATE_RE.finditer(arg.value):
                        if m.group(1) not in names:
                            self.err("template-var", f"template placeholder {{{m.group(1)}}} is not a parameter of {e.name}", arg.span)
                    continue
                self.term_type(arg, want, scope)
                for v in ir.term_vars(arg):
                    if v.name not in names:
                        self.err("unsafe-variable", f"variable {v.name} is not a parameter of skill {e.name}", v.span)

    def resolve_action(self, action: ir.Action, scope: _Scope) -> tuple[str, tuple[ir.Param, ...]] | None:
        """Check an action against its operator or skill; return (kind, params)."""
        if action.name in self.operators:
            target = self.operators[action.name]
            kind = "operator"
        elif action.name in self.skills:
            target = self.skills[action.name]  # type: ignore[assignment]
            kind = "skill"
        else:
            self.err(
                "unresolved-action",
                f"action {action.name} resolves to no operator or skill",
                action.span,
                notes=self._action_notes(action.name),
            )
            for a in action.args:
                self.term_type(a, "any", scope)
            return None
        params = target.params
        if len(params) != len(action.args):
            self.err(
                "action-arity",
                f"{kind} {action.name} takes {len(params)} argument(s) ({', '.join(p.dsl() for p in params)}), given {len(action.args)}",
                action.span,
            )
            return None
        for arg, p in zip(action.args, params):
            self.term_type(arg, p.type, scope)
        return kind, params

    def check_operator(self, e: ir.Operator) -> None:
        scope = _Scope()
        self.check_params(e.params, scope)
        self.literals(e.pre, scope)
        for lit in e.eff:
            if not isinstance(lit, ir.AtomLit) or lit.prev:
                self.err("bad-effect", "an effect is an atom or `not atom`", getattr(lit, "span", e.span))
        self.literals(tuple(l for l in e.eff if isinstance(l, ir.AtomLit)), scope)
        bound = self.safety_of(e.pre, {p.var for p in e.params}, "precondition", e.span)
        skill = self.skills.get(e.skill)
        if skill is None:
            self.err("unknown-skill", f"operator {e.name} binds undefined skill {e.skill}", e.span, notes=self._suggest(e.skill, self.skills))
        elif len(skill.params) != len(e.skill_args):
            self.err(
                "skill-arity",
                f"skill {e.skill} takes {len(skill.params)} argument(s) ({', '.join(p.dsl() for p in skill.params)}), "
                f"operator {e.name} passes {len(e.skill_args)}",
                e.span,
            )
        else:
            for arg, p in zip(e.skill_args, skill.params):
                have = self._infer(arg, scope)
                if not self.compatible(have, p.type):
                    self.err("skill-arg-type", f"skill {e.skill} expects {p.var}: {p.type}, operator {e.name} passes {arg.dsl()} : {have}", getattr(arg, "span", e.span))
                self.term_type(arg, p.type, scope)
        for arg in e.skill_args:
            for v in ir.term_vars(arg):
                if v.name not in bound:
                    self.err("unsafe-variable", f"variable {v.name} of the skill call is not a parameter or bound by `pre`", v.span)
        for lit in e.eff:
            if isinstance(lit, ir.AtomLit):
                for v in _atom_vars(lit.atom):
                    if v.name not in bound:
                        self.err("unsafe-variable", f"variable {v.name} of an effect is not a parameter or bound by `pre`", v.span)

    def check_behaviour(self, guard: tuple[ir.Literal, ...], action: ir.Action, span: Span | None) -> None:
        scope = _Scope()
        self.literals(guard, scope)
        resolved = self.resolve_action(action, scope)
        op = self.operators.get(action.name) if resolved and resolved[0] == "operator" else None
        extra = []
        bound_by_pre: set[str] = set()
        if op is not None:
            # an action argument that is an operator parameter bound by `pre` is safe
            pre_bound = set()
            for lit in op.pre:
                if isinstance(lit, ir.AtomLit) and not lit.negated:
                    pre_bound |= {v.name for v in _atom_vars(lit.atom)}
            for arg, p in zip(action.args, op.params):
                if isinstance(arg, ir.Var) and p.var in pre_bound:
                    bound_by_pre.add(arg.name)
        for arg in action.args:
            for v in ir.term_vars(arg):
                extra.append(("action", v))
        self.safety_of(guard, bound_by_pre, "guard", span, extra=extra)
        for a in action.args:
            if isinstance(a, ir.Var) and a.anonymous:
                self.err("unsafe-variable", "`_` cannot be an action argument", a.span)

    def check_monitor(self, e: ir.Monitor) -> None:
        if not e.trigger:
            self.err("monitor-incomplete", f"monitor {e.name} has no trigger", e.span)
        scope = _Scope()
        self.literals(e.trigger, scope)
        self.safety_of(e.trigger, set(), "trigger", e.span)
        if e.recover_rule is not None:
            if e.recover_rule not in self.rules and e.recover_rule not in self.recoveries:
                self.err(
                    "monitor-incomplete",
                    f"monitor {e.name} recovers with {e.recover_rule}, which is no rule or recovery rule",
                    e.span,
                    notes=self._suggest(e.recover_rule, list(self.rules) + list(self.recoveries)),
                )
        elif e.recover_action is not None:
            self.check_behaviour(e.trigger, e.recover_action, e.span)
        for name in e.protect:
            if name not in self.rules and name not in self.recoveries:
                self.err("unknown-rule", f"protected scope names {name}, which is no rule", e.span)

    def check_task(self, e: ir.Task) -> None:
        scope = _Scope()
        self.check_params(e.params, scope)
        self.literals(e.when, scope)
        bound = self.safety_of(e.when, set(), "task trigger", e.span)
        for p in e.params:
            if p.var not in bound:
                self.err("unsafe-variable", f"task parameter {p.var} is not bound by the task's `when`", p.span)
        params = {p.var for p in e.params}
        step_names = set()
        for s in e.steps:
            if s.name in step_names:
                self.err("duplicate-key", f"step {s.name} appears twice in task {e.name}", s.span)
            step_names.add(s.name)
            sc = _Scope()
            sc.types = dict(scope.types)
            self.literals(s.until, sc)
            self.safety_of(s.until, params, "until", s.span)
            if s.rule is not None:
                if s.rule not in self.rules:
                    self.err("step-unresolved", f"step {s.name} of task {e.name} names {s.rule}, which is no L4 rule", s.span, notes=self._suggest(s.rule, self.rules))
            elif s.action is not None:
                resolved = self.resolve_action(s.action, sc)
                if resolved is not None:
                    for arg in s.action.args:
                        for v in ir.term_vars(arg):
                            if v.name not in params:
                                self.err("unsafe-variable", f"variable {v.name} of step {s.name} is not a task parameter", v.span)
        sc = _Scope()
        sc.types = dict(scope.types)
        self.literals(e.done, sc)
        self.safety_of(e.done, params, "done", e.span)


def _binding_vars(a: ir.Atom, thresholds: dict[str, int]) -> set[str]:
    """Variables a positive literal binds, as clingo's grounder does: plain and nested
    variables, and the single variable of an argument like ``X + 1``, ``2 * X - 1`` or ``-X``
    (not ``X / 2``, ``X + Y`` or ``X + X``: those must be bound by another literal)."""
    out: set[str] = set()
    for t in a.args:
        out |= _term_binds(t, thresholds)
    return out


def _term_binds(t: ir.Term, thresholds: dict[str, int]) -> set[str]:
    if isinstance(t, ir.Var):
        return set() if t.anonymous else {t.name}
    if isinstance(t, ir.Func):
        out: set[str] = set()
        for a in t.args:
            out |= _term_binds(a, thresholds)
        return out
    if isinstance(t, (ir.BinOp, ir.Neg)):
        occurrences = [v.name for v in ir.term_vars(t)]
        if len(occurrences) == 1 and _solvable(t, thresholds):
            return set(occurrences)
    return set()


def _solvable(t: ir.Term, thresholds: dict[str, int]) -> bool:
    if isinstance(t, ir.Var):
        return True
    if isinstance(t, ir.Neg):
        return _solvable(t.term, thresholds)
    if isinstance(t, ir.BinOp) and t.op in ("+", "-", "*"):
        var_side, other = (t.left, t.right) if any(True for _ in ir.term_vars(t.left)) else (t.right, t.left)
        if t.op == "*" and _ground_int(other, thresholds) in (0, None):
            return False
        return _solvable(var_side, thresholds)
    return False


def _ground_int(t: ir.Term, thresholds: dict[str, int]) -> int | None:
    if isinstance(t, ir.Int):
        return t.value
    if isinstance(t, ir.Const):
        return thresholds.get(t.name)
    if isinstance(t, ir.Neg):
        v = _ground_int(t.term, thresholds)
        return None if v is None else -v
    if isinstance(t, ir.BinOp) and t.op in ("+", "-", "*"):
        a, b = _ground_int(t.left, thresholds), _ground_int(t.right, thresholds)
        if a is None or b is None:
            return None
        return a + b if t.op == "+" else a - b if t.op == "-" else a * b
    return None


def _atom_vars(a: ir.Atom):
    for t in a.args:
        yield from ir.term_vars(t)


def _agg_global_vars(agg: ir.Aggregate):
    for t in agg.terms:
        yield from ir.term_vars(t)


def _body_deps(body: tuple[ir.Literal, ...], under_agg: bool = False):
    for lit in body:
        if isinstance(lit, ir.AtomLit) and not lit.prev:
            yield lit, (lit.negated or under_agg)
        elif isinstance(lit, ir.Cmp):
            for side in (lit.left, lit.right):
                if isinstance(side, ir.Aggregate):
                    yield from _body_deps(side.body, True)
