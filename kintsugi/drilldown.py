"""Drill-down and comparison: why an atom holds or does not, and where two KBs part ways.

``explain_atom(engine, state, "best_prior(N)")`` answers "why is there no ``best_prior``?":
when matching atoms hold, their minimum-height proofs; when none does, each clause of
the predicate in source order and every literal that blocks it (with values), and, for
a blocking positive literal, the same question again one level down (depth-limited).

``compare(a, b, state)`` decides one state under two KBs and reports the action and rule
of each and the first proof node (in pre-order) where the two proofs differ.
"""

from __future__ import annotations

from dataclasses import dataclass

import clingo

from . import ir
from .engine import Decision, Engine, State, fact_to_asp
from .errors import StateError
from .matching import Model, evaluate, unify, unify_seed
from .proof import ProofNode, Prover
from .whynot import Part, parts_of, walk

MAX_MATCHES = 5


@dataclass(frozen=True)
class Why:
    """One node of a drill-down: a statement, the KB entry it is about, and what explains it."""

    text: str
    key: str
    holds: bool
    children: tuple["Why", ...] = ()
    proof: ProofNode | None = None

    def to_dict(self) -> dict:
        d: dict = {"text": self.text, "key": self.key, "holds": self.holds}
        if self.proof is not None:
            d["proof"] = self.proof.to_dict()
        if self.children:
            d["children"] = [c.to_dict() for c in self.children]
        return d

    def render(self, prefix: str = "") -> str:
        lines = [f"{self.text}  [{self.key}]"]
        if self.proof is not None:
            lines += ["    " + x for x in self.proof.render().split("\n")]
        self._kids(lines, "")
        return "\n".join(lines)

    def _kids(self, lines: list[str], prefix: str) -> None:
        for i, c in enumerate(self.children):
            last = i == len(self.children) - 1
            lines.append(prefix + ("└── " if last else "├── ") + f"{c.text}  [{c.key}]")
            sub = prefix + ("    " if last else "│   ")
            if c.proof is not None:
                lines += [sub + "    " + x for x in c.proof.render().split("\n")]
            c._kids(lines, sub)


def solve_model(engine: Engine, state: State) -> Model:
    """Ground the engine's compiled program with a state (its own Control, not the decision cache)."""
    engine.validate(state)
    ctl = clingo.Control(["--warn=none"], logger=lambda c, m: None)
    facts = [fact_to_asp(f) + "." for f in state.facts] + [f"prev({fact_to_asp(f)})." for f in state.prev]
    ctl.add("base", [], engine.asp + "\n" + "\n".join(facts))
    ctl.ground([("base", [])])
    return Model(ctl, engine.input_preds)


def parse_atom(text: str) -> ir.AtomLit:
    from .syntax import parse_part

    body = parse_part(text.strip().rstrip("."), "body", "<atom>")
    if len(body) != 1 or not isinstance(body[0], ir.AtomLit) or body[0].negated:
        raise StateError(f"--explain takes one atom, e.g. best_prior(N) or prev at(kitchen), got {text!r}")
    return body[0]


def symbol_term(s: clingo.Symbol) -> ir.Term:
    if s.type == clingo.SymbolType.Number:
        return ir.Int(s.number)
    if s.type == clingo.SymbolType.String:
        return ir.Str(s.string)
    if not s.arguments:
        return ir.Const(s.name)
    return ir.Func(s.name, tuple(symbol_term(a) for a in s.arguments))


class Drill:
    def __init__(self, engine: Engine, model: Model):
        self.e = engine
        self.c = engine.checked
        self.model = model
        self.thr = dict(self.c.thresholds)
        self.prover = Prover(engine.by_head, model, engine.fact_keys, engine.field_keys, engine.derived_keys)
        self.clauses: dict[str, list[ir.Clause]] = {}
        for entry in self.c.kb.entries:
            if isinstance(entry, ir.Relation):
                self.clauses.setdefault(entry.name, []).extend(entry.clauses)

    def pred_key(self, l: ir.AtomLit) -> str | None:
        return self.e.field_keys.get(l.atom.pred) if l.prev else self.e.derived_keys.get(l.atom.pred)

    def explain(self, lit: ir.AtomLit, depth: int) -> Why:
        a = lit.atom
        sig = self.c.signatures.get(a.pred)
        if sig is None:
            known = sorted(self.c.signatures)
            from .states import did_you_mean

            raise StateError(f"--explain {a.dsl()}: {a.pred} is not a predicate of this KB{did_you_mean(a.pred, known)}")
        if len(sig.types) != a.arity:
            raise StateError(f"--explain {a.dsl()}: {a.pred} takes {len(sig.types)} argument(s), given {a.arity}")
        key = self.e.field_keys.get(a.pred, sig.key) if lit.prev else sig.key
        shown = ("prev " if lit.prev else "") + a.dsl()
        matches = []
        for sym in self.model.lookup(a.pred, a.arity, lit.prev):
            if _matches(a, sym):
                matches.append(sym)
        if matches:
            kids = []
            for sym in matches[:MAX_MATCHES]:
                target = clingo.Function("prev", [sym]) if lit.prev else sym
                proof = self.prover.best(target)
                kids.append(Why(("prev " if lit.prev else "") + str(sym) + " holds", key, True, (), proof))
            more = f" (showing {MAX_MATCHES} of {len(matches)})" if len(matches) > MAX_MATCHES else ""
            return Why(f"{shown}: {len(matches)} matching atom(s) hold{more}", key, True, tuple(kids))
        if lit.prev:
            return Why(f"{shown} does not hold: the previous step gave no such {a.pred} field", key, False)
        if sig.kind == "raw":
            return Why(f"{shown} does not hold: no such raw fact in the state (the adapter reports it)", key, False)
        if sig.kind == "builtin":
            return Why(f"{shown} does not hold", key, False)
        clauses = self.clauses.get(a.pred, [])
        if not clauses:
            return Why(f"{shown} does not hold: {a.pred} has no clauses", key, False)
        kids = []
        for i, cl in enumerate(clauses, 1):
            kids.append(self.clause(cl, i, a, key, depth))
        return Why(f"{shown} does not hold: no clause of {a.pred} derives it", key, False, tuple(kids))

    def clause(self, cl: ir.Clause, i: int, pattern: ir.Atom, key: str, depth: int) -> Why:
        where = f"clause {i} (line {cl.span.line})" if cl.span.line else f"clause {i}"
        head_text = cl.dsl().rstrip(".") if hasattr(cl, "dsl") else cl.head.dsl()
        seed: dict = {}
        thr = {("const", n): ir.Int(v) for n, v in self.thr.items()}
        head = ir.substitute_atom(cl.head, thr)
        for t, p in zip(head.args, pattern.args):
            if ir.is_ground(p) and not ir.has_anonymous(p):
                sym = evaluate(p, {})
                if sym is None:
                    continue
                r = unify_seed(t, sym, seed)
                if r is None:
                    return Why(f"{where}: head {cl.head.dsl()} does not match {pattern.dsl()}", key, False)
                seed = r
        if not cl.body:
            return Why(f"{where}: {head_text} is a fact for other arguments", key, False)
        at: list = []
        parts = parts_of("body", cl.body, key, self.thr, self.pred_key)
        fails, _ = walk(parts, self.model, self.thr, seed, at)
        kids = []
        for f, (part, bindings) in zip(fails, at):
            sub_kids: tuple = ()
            lit = part.lit
            if depth > 1 and isinstance(lit, ir.AtomLit) and not lit.negated and not lit.atom.pred.startswith("k_"):
                inst = []
                for b in bindings[:2]:
                    sub = {k: symbol_term(v) for k, v in b.sub}
                    one = ir.AtomLit(ir.substitute_atom(lit.atom, sub), False, lit.prev)
                    if one not in inst:
                        inst.append(one)
                sub_kids = tuple(self.explain(x, depth - 1) for x in inst)
            kids.append(Why(f"{f.literal}: {f.text}", f.key, False, sub_kids))
        return Why(f"{where}: {head_text}", key, False, tuple(kids))


def _matches(a: ir.Atom, sym: clingo.Symbol) -> bool:
    sub: dict = {}
    for t, s in zip(a.args, sym.arguments):
        r = unify(t, s, sub)
        if r is None:
            return False
        sub = r
    return True


def explain_atom(engine: Engine, state: State, text: str, depth: int = 3) -> Why:
    model = solve_model(engine, state)
    return Drill(engine, model).explain(parse_atom(text), max(1, depth))


# ------------------------------------------------------------------ compare


@dataclass(frozen=True)
class Comparison:
    a: Decision
    b: Decision
    #: (path of node texts shared by both proofs, node in A or None, node in B or None)
    first_difference: tuple[tuple[str, ...], ProofNode | None, ProofNode | None] | None

    @property
    def same_action(self) -> bool:
        return (self.a.status, self.a.action) == (self.b.status, self.b.action)

    def to_dict(self) -> dict:
        diff = None
        if self.first_difference is not None:
            path, x, y = self.first_difference
            diff = {"path": list(path), "a": _node(x), "b": _node(y)}
        return {"same_action": self.same_action, "same_rule": self.a.rule_key == self.b.rule_key, "a": _brief(self.a), "b": _brief(self.b), "first_difference": diff}

    def render(self, name_a: str, name_b: str) -> str:
        out = [f"A {name_a}: {_line(self.a)}", f"B {name_b}: {_line(self.b)}"]
        out.append("same action" + (" and rule" if self.a.rule_key == self.b.rule_key else ", different rule") if self.same_action else "different action")
        if self.first_difference is None:
            out.append("proofs: identical" if self.a.trace is not None else "proofs: none")
        else:
            path, x, y = self.first_difference
            out.append("first differing proof node" + (f" (under {' > '.join(path)})" if path else "") + ":")
            out.append(f"  A: {x.label() if x else '(no node here)'}")
            out.append(f"  B: {y.label() if y else '(no node here)'}")
        return "\n".join(out)


def _line(d: Decision) -> str:
    if d.status != "action":
        return d.status
    return f"{d.action} by {d.rule_key} (priority {d.priority})"


def _brief(d: Decision) -> dict:
    return {"status": d.status, "action": d.action, "rule_key": d.rule_key, "priority": d.priority}


def _node(n: ProofNode | None) -> dict | None:
    return None if n is None else {"atom": n.text, "key": n.key, "kind": n.kind}


def first_difference(x: ProofNode | None, y: ProofNode | None, path: tuple[str, ...] = ()):
    if x is None and y is None:
        return None
    if x is None or y is None or (x.text, x.key, x.kind) != (y.text, y.key, y.kind):
        return path, x, y
    for i in range(max(len(x.children), len(y.children))):
        cx = x.children[i] if i < len(x.children) else None
        cy = y.children[i] if i < len(y.children) else None
        d = first_difference(cx, cy, path + (x.text,))
        if d is not None:
            return d
    return None


def compare(a: Engine, b: Engine, state: State) -> Comparison:
    da = a.decide(state, why_not=True)
    db = b.decide(state, why_not=True)
    return Comparison(da, db, first_difference(da.trace, db.trace))


__all__ = ["Why", "explain_atom", "compare", "Comparison", "first_difference", "solve_model", "Part"]
