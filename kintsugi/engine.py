"""The executor: ``Engine(kb).decide(state) -> Decision(action, rule_key, trace)``.

One call per state. A decision is taken on one of two paths that give the same
model of the compiled program:

* the fast path (:mod:`kintsugi.fastpath`, the default): the compiled clauses
  evaluated in Python, candidates tried in rank order, the static part computed once
  per engine, components that read state memoised on their inputs;
* the fresh solve (:meth:`Engine.solve`, used for why-not requests, for states the
  fast path does not model, and always with ``Engine(fast=False)``): the program,
  parsed into clingo's AST once, grounded with the state facts in a fresh
  ``clingo.Control`` (stratified programs are fully evaluated by the grounder).

Either way the winner is read from ``k_win/3``: priority (higher first), then
declaration order, then action arguments (clingo's symbol order), then skill
arguments. The proof tree is built for the winner only, by the same code on both paths.

Decisions are cached on the exact frozen state (raw facts + previous-step fields),
so a repeated symbolic state costs a dictionary lookup.
"""

from __future__ import annotations

import re
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import clingo
import clingo.ast

from . import ir
from .checker import BUILTIN_DERIVED_KEY, Checked, check
from .compiler import Candidate, Program, compile_kb
from .domain import PrimitiveCall
from .errors import EngineError, StateError
from .facts import IDENT_RE, State, fact_to_asp, fact_to_symbol, symbol_to_fact, symbol_to_value, value_to_asp, value_to_symbol
from .fastmodel import FastModel
from .fastpath import FastPath, Unsupported
from .fastplan import to_symbol
from .matching import Model, evaluate
from .proof import ProofNode, Prover, WhyNot, index_clauses, name_anonymous, partial_text
from .states import load_state, parse_asp_state
from .syntax import kb_from_modules, load_modules
from .whynot import render_decision, why_not

__all__ = [
    "CACHE_SIZE", "ENGINE_CHOICES", "ENGINE_ENV", "Decision", "Engine", "IDENT_RE", "State", "default_fast", "fact_to_asp", "fact_to_symbol",
    "load_state", "parse_asp_state", "symbol_to_fact", "symbol_to_value", "trace_within_kb", "value_to_asp", "value_to_symbol",
]

CACHE_SIZE = 4096


# ------------------------------------------------------------------ decisions


@dataclass(frozen=True)
class Decision:
    status: str  # "action" | "none" | "done"
    action: str | None = None
    rule_key: str | None = None
    rule: str | None = None
    priority: int | None = None
    operator: str | None = None
    skill: str | None = None
    calls: tuple[PrimitiveCall, ...] = ()
    effects: tuple[str, ...] = ()
    trace: ProofNode | None = None
    why_not: tuple[WhyNot, ...] = ()
    fired: tuple[tuple[str, str, int], ...] = ()
    fields: tuple[tuple, ...] = ()
    action_fact: tuple | None = None
    #: L3: the previous decision's effect literals that do not hold in this state ("op: lit")
    failed_effects: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {
            "status": self.status,
            "action": self.action,
            "rule": self.rule,
            "rule_key": self.rule_key,
            "priority": self.priority,
            "operator": self.operator,
            "skill": self.skill,
            "calls": [{"primitive": c.name, "args": list(c.args)} for c in self.calls],
            "effects": list(self.effects),
            "trace": self.trace.to_dict() if self.trace else None,
            "why_not": [w.to_dict() for w in self.why_not],
            "fired": [{"key": k, "action": a, "priority": p} for k, a, p in self.fired],
            "failed_effects": list(self.failed_effects),
        }

    def render(self) -> str:
        return render_decision(self)


def trace_within_kb(decision: Decision, kb: ir.KB) -> list[str]:
    """``Trace(a) ⊆ K``: every trace node names an entry of the KB (or the built-in ``did`` field).

    Returns the offending node texts (empty when the trace is contained in the KB)."""
    keys = set(kb.keys()) | {"L0.field.did", BUILTIN_DERIVED_KEY}
    bad = []
    if decision.trace is not None:
        for node in decision.trace.walk():
            if node.key not in keys:
                bad.append(f"{node.text} [{node.key}]")
    for w in decision.why_not:
        if w.key not in keys:
            bad.append(f"why-not {w.name} [{w.key}]")
    return bad


# ------------------------------------------------------------------ engine


#: ``KINTSUGI_ENGINE=clingo`` makes every engine of the process (and of its workers) take the
#: fresh clingo solve for every decision; ``fast`` (the default) takes the fast path where it
#: applies. ``kintsugi <command> --engine clingo|fast`` sets it.
ENGINE_ENV = "KINTSUGI_ENGINE"
ENGINE_CHOICES = ("fast", "clingo")


def default_fast() -> bool:
    """Whether new engines use the fast path, from ``$KINTSUGI_ENGINE`` (default ``fast``)."""
    import os

    value = os.environ.get(ENGINE_ENV, "fast").strip().lower() or "fast"
    if value not in ENGINE_CHOICES:
        raise EngineError(f"{ENGINE_ENV}={value!r}: choose one of {', '.join(ENGINE_CHOICES)}")
    return value == "fast"


class Engine:
    """Compiled KB ready to decide. Construct with :meth:`from_file` or from a KB object.

    ``fast=None`` (the default) follows ``$KINTSUGI_ENGINE``; ``fast=False`` decides every
    state with a fresh clingo solve.
    """

    def __init__(self, kb: ir.KB | Checked, *, cache_size: int = CACHE_SIZE, fast: bool | None = None):
        if fast is None:
            fast = default_fast()
        self.checked = kb if isinstance(kb, Checked) else check(kb)
        self.kb = self.checked.kb
        self.program: Program = compile_kb(self.checked)
        self.asp = self.program.asp(annotate=False)
        self._stms: list = []
        try:
            clingo.ast.parse_string(self.asp, self._stms.append)
        except RuntimeError as e:  # pragma: no cover - the checker should prevent this
            raise EngineError(f"clingo rejected the compiled program: {e}") from None
        self.candidates = {c.index: c for c in self.program.candidates}
        self.field_names = set(self.checked.fields)
        sigs = self.checked.signatures
        self.fact_keys = {n: s.key for n, s in sigs.items() if s.kind == "raw"}
        self.field_keys = {n: s.key for n, s in sigs.items() if s.kind in ("field", "builtin")}
        self.derived_keys = {n: s.key for n, s in sigs.items()}
        self.input_preds = set(self.fact_keys) | {"prev"}
        self.persisted = sorted(n for n in self.field_names if n != "did")
        self._persisted_arity = [(n, len(sigs[n].types)) for n in self.persisted]
        self.by_head = index_clauses(self.program.clauses)
        self._facts: dict[clingo.Symbol, tuple] = {}
        #: (candidate, action, skill arguments) -> action text, calls, effects, did fact (decisions without proof)
        self._bound: dict[tuple, tuple] = {}
        #: the same for a fast-path winner, keyed by its k_win argument values (no clingo symbols)
        self._bound_values: dict[tuple, tuple] = {}
        #: k_efail argument values -> the failed effect's text (fast-path models)
        self._efail_texts: dict[tuple, str | None] = {}
        self.named_clauses = [name_anonymous(c) for c in self.program.clauses]
        self.cache: OrderedDict = OrderedDict()
        self.cache_size = cache_size
        self.stats = {"decisions": 0, "cache_hits": 0, "solves": 0, "fast": 0}
        #: the Python fast path (kintsugi.fastpath); None when off or the program is outside it
        self.fast = None
        if fast:
            try:
                self.fast = FastPath(self)
            except Unsupported:
                self.fast = None

    @classmethod
    def from_file(cls, path: str | Path, **kw) -> "Engine":
        return cls(kb_from_modules(load_modules(path)), **kw)

    # -------------------------------------------------------- state checks
    def validate(self, state: State) -> None:
        sigs = self.checked.signatures
        for f in state.facts:
            self._validate_fact(f, sigs, ("raw",), "state fact")
        for f in state.prev:
            self._validate_fact(f, sigs, ("field", "builtin"), "previous-step fact")

    def _validate_fact(self, f: tuple, sigs, kinds, what: str) -> None:
        if not f or not isinstance(f[0], str):
            raise StateError(f"{what} {list(f)!r}: expected [predicate, args...]")
        sig = sigs.get(f[0])
        if sig is None or sig.kind not in kinds:
            allowed = sorted(n for n, s in sigs.items() if s.kind in kinds)
            raise StateError(
                f"{what} {fact_to_asp(f)}: {f[0]} is not a declared "
                f"{'S0 raw fact' if 'raw' in kinds else 'L0 field'} (known: {', '.join(allowed) or 'none'})"
            )
        if len(sig.types) != len(f) - 1:
            raise StateError(f"{what} {fact_to_asp(f)}: {f[0]} takes {len(sig.types)} argument(s), given {len(f) - 1}")
        for v, t in zip(f[1:], sig.types):
            if t == "int" and not (isinstance(v, int) and not isinstance(v, bool)):
                raise StateError(f"{what} {fact_to_asp(f)}: argument {v!r} must be an int ({sig.key})")
            if t not in ("int", "any", "str") and isinstance(v, int):
                raise StateError(f"{what} {fact_to_asp(f)}: argument {v!r} must be a {t} symbol, not an int ({sig.key})")

    # -------------------------------------------------------- solving
    def _ground(self, facts_text: str) -> clingo.Control:
        ctl = clingo.Control(["--warn=none"], logger=lambda c, m: None)
        with clingo.ast.ProgramBuilder(ctl) as b:
            for s in self._stms:
                b.add(s)
        ctl.add("base", [], facts_text)
        ctl.ground([("base", [])])
        self.stats["solves"] += 1
        return ctl

    def solve(self, state: State) -> Model:
        """The fresh-solve path: ground the program with the state's facts in a new Control."""
        lines = [fact_to_asp(f) + "." for f in state.facts]
        lines += [f"prev({fact_to_asp(f)})." for f in state.prev]
        return Model(self._ground("\n".join(lines)), self.input_preds)

    def decide(self, state: State, *, why_not: bool = False, validate: bool = True, trace: bool = True) -> Decision:
        """Decide one state. ``trace=False`` skips the proof (the action, rule and skill call
        are the same; effects then show unbound precondition variables) and, unless
        ``why_not`` is set, the why-not of a state where no rule fires; rollouts use it
        and rebuild traces only for the episodes they report."""
        self.stats["decisions"] += 1
        key = (state.facts, state.prev, why_not, trace)
        hit = self.cache.get(key)
        if hit is not None:
            self.cache.move_to_end(key)
            self.stats["cache_hits"] += 1
            return hit
        if validate:
            self.validate(state)
        decision = None
        if self.fast is not None and not why_not:
            try:
                decision = self._decide_from(self.fast.model(state), why_not, trace)
                self.stats["fast"] += 1
            except Unsupported:
                decision = None
        if decision is None:
            decision = self._decide_from(self.solve(state), why_not, trace)
        self.cache[key] = decision
        if len(self.cache) > self.cache_size:
            self.cache.popitem(last=False)
        return decision

    def _decide_from(self, model: Model, why_not: bool, trace: bool = True) -> Decision:
        if not trace and not why_not and type(model) is FastModel:
            quick = self._decide_values(model)
            if quick is not None:
                return quick
        if any(not a.is_fact for a in model.ctl.symbolic_atoms.by_signature("k_win", 3)):  # pragma: no cover
            raise EngineError("the grounder left candidate actions undecided; the program is not stratified")
        winners = [(self.candidates[s.arguments[0].number], s.arguments[1], s.arguments[2]) for s in model.lookup("k_win", 3)]
        fields = []
        as_facts = getattr(model, "facts", None)  # the fast path's model gives the facts directly
        for name in self.persisted:
            arity = len(self.checked.signatures[name].types)
            fields.extend(as_facts(name, arity) if as_facts is not None else (self._fact(s) for s in model.lookup(name, arity)))
        failed_effects = self._failed_effects(model)
        prover = Prover(self.by_head, model, self.fact_keys, self.field_keys, self.derived_keys)
        fired_view: tuple = ()
        if why_not:
            fired = [(self.candidates[s.arguments[0].number], s.arguments[1]) for s in model.lookup("k_fires", 3)]
            fired.sort(key=lambda x: (-x[0].priority, x[0].order, x[0].index))
            fired_view = tuple((c.key, str(a), c.priority) for c, a in fired)
        if not winners:
            tasks = {tuple(s.arguments) for s in model.lookup("k_task", 2)}
            tdone = {tuple(s.arguments) for s in model.lookup("k_tdone", 2)}
            status = "done" if tasks and tasks <= tdone else "none"
            # why no rule fired, unless neither an explanation nor a proof was asked for
            # (a rollout or a screen only needs the outcome)
            wn = self._why_not(model, None, prover) if why_not or trace else ()
            return Decision(status, why_not=wn, fired=fired_view, fields=tuple(sorted(fields, key=str)), failed_effects=failed_effects)
        # k_win holds the best-ranked candidate's instances, sorted in clingo's symbol order
        cand, action, skill_args = winners[0]
        if not trace and not why_not:
            # without a proof, the action's text, skill calls, effects and `did` fact are a
            # function of the candidate and the two symbols: kept, as rollouts repeat them
            bound = self._bound.get((cand.index, action, skill_args))
            if bound is None:
                if len(self._bound) > 50_000:
                    self._bound.clear()
                sub = {p.name: a for p, a in zip(cand.action.args, action.arguments) if isinstance(p, ir.Var)}
                bound = self._bound[(cand.index, action, skill_args)] = (
                    str(action), self._bind_skill(cand, skill_args), self._effects(cand, sub), symbol_to_fact(clingo.Function("did", [action])))
            text, calls, effects, action_fact = bound
            fields.append(action_fact)
            return Decision(
                "action", action=text, rule_key=cand.key, rule=cand.name, priority=cand.priority, operator=cand.operator, skill=cand.skill,
                calls=calls, effects=effects, trace=None, why_not=(), fired=fired_view, fields=tuple(sorted(fields, key=str)),
                action_fact=action_fact, failed_effects=failed_effects,
            )
        atom = clingo.Function("k_fires", [clingo.Number(cand.index), action, skill_args])
        root = None
        sub = {}
        if trace:
            proof = None
            for ci in cand.clauses:
                found = prover.best_with(self.named_clauses[ci], atom)
                if found is not None:
                    proof, sub = found
                    break
            if proof is None:  # pragma: no cover - every fired atom has a support
                raise EngineError(f"no support found for {atom}")
            root = ProofNode(str(action), cand.key, "action", proof.children, proof.where)
        else:
            for p, a in zip(cand.action.args, action.arguments):
                if isinstance(p, ir.Var):
                    sub[p.name] = a
        calls = self._bind_skill(cand, skill_args)
        effects = self._effects(cand, sub)
        action_fact = symbol_to_fact(clingo.Function("did", [action]))
        wn = self._why_not(model, cand, prover) if why_not else ()
        fields.append(action_fact)
        return Decision(
            "action",
            action=str(action),
            rule_key=cand.key,
            rule=cand.name,
            priority=cand.priority,
            operator=cand.operator,
            skill=cand.skill,
            calls=calls,
            effects=effects,
            trace=root,
            why_not=wn,
            fired=fired_view,
            fields=tuple(sorted(fields, key=str)),
            action_fact=action_fact,
            failed_effects=failed_effects,
        )

    def _decide_values(self, model: FastModel) -> Decision | None:
        """A decision without proof on a fast-path model, read from its tuples: the winner is
        the first ``k_win`` atom in clingo's order, as in :meth:`_decide_from`, whose symbols
        are built only the first time that winner is seen; None when nothing fires (the
        general code decides "done" or "none")."""
        win = model.first("k_win", 3)
        if win is None:
            return None
        bound = self._bound_values.get(win)
        if bound is None:
            if len(self._bound_values) > 50_000:
                self._bound_values.clear()
            cand = self.candidates[win[0]]
            action, skill_args = to_symbol(win[1]), to_symbol(win[2])
            sub = {p.name: a for p, a in zip(cand.action.args, action.arguments) if isinstance(p, ir.Var)}
            bound = self._bound_values[win] = (
                cand, str(action), self._bind_skill(cand, skill_args), self._effects(cand, sub), symbol_to_fact(clingo.Function("did", [action])))
        cand, text, calls, effects, action_fact = bound
        fields = []
        for name, arity in self._persisted_arity:
            fields.extend(model.facts(name, arity))
        failed_effects = self._failed_effects(model)
        fields.append(action_fact)
        return Decision(
            "action", action=text, rule_key=cand.key, rule=cand.name, priority=cand.priority, operator=cand.operator, skill=cand.skill,
            calls=calls, effects=effects, trace=None, why_not=(), fired=(), fields=tuple(sorted(fields, key=str)),
            action_fact=action_fact, failed_effects=failed_effects,
        )

    def _fact(self, s: clingo.Symbol) -> tuple:
        """symbol_to_fact, memoised: persisted fields repeat from step to step."""
        f = self._facts.get(s)
        if f is None:
            if len(self._facts) > 200_000:
                self._facts.clear()
            f = self._facts[s] = symbol_to_fact(s)
        return f

    def _bind_skill(self, cand: Candidate, skill_args: clingo.Symbol) -> tuple[PrimitiveCall, ...]:
        skill = self.checked.skills[cand.skill]
        values = [symbol_to_value(a) for a in skill_args.arguments] if skill_args.name == "k_args" else []
        env = {p.var: v for p, v in zip(skill.params, values)}
        calls = []
        for call in skill.calls:
            args = []
            for a in call.args:
                if isinstance(a, ir.Str):
                    args.append(re.sub(r"\{([A-Za-z_][A-Za-z0-9_]*)\}", lambda m: str(env.get(m.group(1), m.group(0))), a.value))
                elif isinstance(a, ir.Var):
                    args.append(env[a.name])
                elif isinstance(a, ir.Int):
                    args.append(a.value)
                elif isinstance(a, ir.Const):
                    args.append(a.name)
                else:
                    v = evaluate(a, {k: clingo.parse_term(value_to_asp(x)) for k, x in env.items()})
                    args.append(symbol_to_value(v) if v is not None else a.dsl())
            calls.append(PrimitiveCall(call.name, tuple(args)))
        return tuple(calls)

    def _effects(self, cand: Candidate, sub) -> tuple[str, ...]:
        op = self.checked.operators.get(cand.operator) if cand.operator else None
        if op is None or not op.eff:
            return ()
        # effects are stated over the operator's parameters: bind them from the action
        act_sub = {}
        for p, a in zip(op.params, cand.action.args):
            v = evaluate(a, sub)
            if v is not None:
                act_sub[p.var] = v
        out = []
        for lit in op.eff:
            if isinstance(lit, ir.AtomLit):
                out.append(("not " if lit.negated else "") + partial_text(lit.atom, act_sub))
        return tuple(out)

    def _failed_effects(self, model: Model) -> tuple[str, ...]:
        """``k_efail(Op, I, Args)`` atoms as ``op(args): literal`` texts, sorted."""
        if type(model) is FastModel:  # from the tuples; each text made once per engine
            tuples = model.ev.rel(("k_efail", 3)).tuples
            if not tuples:
                return ()
            known = self._efail_texts
            if len(known) > 50_000:
                known.clear()
            out = []
            for t in tuples:
                text = known.get(t, known)
                if text is known:
                    text = known[t] = self._efail_text(clingo.Function("k_efail", [to_symbol(v) for v in t]))
                if text is not None:
                    out.append(text)
            return tuple(sorted(out))
        return tuple(sorted(t for t in map(self._efail_text, model.lookup("k_efail", 3)) if t is not None))

    def _efail_text(self, s: clingo.Symbol) -> str | None:
        op = self.checked.operators.get(s.arguments[0].name)
        if op is None:  # pragma: no cover - the compiler only emits declared operators
            return None
        lit = op.eff[s.arguments[1].number]
        args = list(s.arguments[2].arguments) if s.arguments[2].name == "k_args" else []
        sub = {p.var: a for p, a in zip(op.params, args)}
        act = f"{op.name}({', '.join(str(a) for a in args)})" if args else op.name
        return f"{act}: {'not ' if lit.negated else ''}{partial_text(lit.atom, sub)}"

    def _why_not(self, model: Model, winner: Candidate | None, prover: Prover) -> tuple[WhyNot, ...]:
        return why_not(self, model, winner, prover)
