"""Property test: the clingo engine and the plain-Python reference interpreter agree.

Random small KBs are generated as DSL text (typed raw facts, a field, recursive and
stratified predicates with negation, comparisons, arithmetic and aggregates,
operators with preconditions, rules with tied priorities, monitors, recovery rules
and task schemas), parsed and checked; random states over a small universe are
decided by both. The winner, its rule key, the whole fired list and the status must
agree, every atom of the engine's proof must be true in the reference's model, and
the trace must stay inside the KB.

``KINTSUGI_EQUIV_EXAMPLES`` (default 200) sets the number of KBs; set
``KINTSUGI_EQUIV_RANDOM=1`` to draw fresh examples instead of the fixed sequence.
"""

from __future__ import annotations

import os
import random
import re
import time
from collections import Counter

import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

from kintsugi.checker import check
from kintsugi.engine import Engine, State, trace_within_kb
from kintsugi.errors import KBSyntaxError, KBTypeError
from kintsugi.reference import ReferenceInterpreter, format_value, value_from_state
from kintsugi.syntax import kb_from_text

EXAMPLES = int(os.environ.get("KINTSUGI_EQUIV_EXAMPLES", "200"))
RANDOM = os.environ.get("KINTSUGI_EQUIV_RANDOM") == "1"
#: skip shrinking (long random hunts: report the first failure as found)
NO_SHRINK = os.environ.get("KINTSUGI_EQUIV_NOSHRINK") == "1"
STATES_PER_KB = 6
MIN_VALID_RATIO = 0.8

SYMS = ["a", "b", "c"]
INTS = [0, 1, 2, 3]
PRIORITIES = [10, 20, 20, 30, 50]
CMP = ["<", "<=", ">", ">=", "=", "!="]


def compat(have: str, want: str) -> bool:
    return have == want or (have != "int" and want != "int")


class Gen:
    """Draws every choice from hypothesis (0 is always the simplest choice)."""

    def __init__(self, data):
        self.data = data

    def n(self, lo: int, hi: int) -> int:
        return self.data.draw(st.integers(lo, hi))

    def pick(self, xs):
        return xs[self.n(0, len(xs) - 1)]

    def coin(self, pct: int) -> bool:
        return self.n(0, 99) >= 100 - pct


class Clause:
    """Builds one body (and the variables it binds), type-directed so the checker accepts it."""

    def __init__(self, g: Gen, kbgen: "KBGen", scope: dict[str, str] | None = None):
        self.g = g
        self.kb = kbgen
        self.scope = dict(scope or {})  # bound variable -> type
        self.lits: list[str] = []
        self.count = 0
        self.computed: set[str] = set()  # variables whose value comes from arithmetic
        while any(v == f"V{self.count + 1}" for v in self.scope):  # never reuse an outer name
            self.count += 1
        self.count += 50 if self.scope else 0

    def fresh(self, prefix: str = "V") -> str:
        self.count += 1
        return f"{prefix}{self.count}"

    def bound(self, typ: str) -> list[str]:
        return [v for v, t in self.scope.items() if compat(t, typ)]

    def const(self, typ: str) -> str:
        if typ == "int":
            return str(self.g.pick(INTS + ["lim"] if self.kb.threshold else INTS))
        return self.g.pick(SYMS)

    def arg(self, typ: str, new: dict[str, str] | None, anon: bool = True) -> str:
        """A term for a position of type ``typ``; ``new`` collects fresh variables (positive literals)."""
        options = ["const"]
        if self.bound(typ):
            options += ["var", "var"]
        if new is not None:
            options += ["new", "new"]
        if anon:
            options.append("anon")
        kind = self.g.pick(options)
        if kind == "var":
            return self.g.pick(self.bound(typ))
        if kind == "new":
            olds = [v for v, t in new.items() if compat(t, typ)]
            if olds and self.g.coin(20):
                return self.g.pick(olds)  # repeated variable inside one literal
            v = self.fresh()
            new[v] = typ
            if typ == "int" and self.g.coin(10):  # clingo solves `V + c`, `c * V`, `-V` for V
                self.computed.add(v)
                return self.g.pick([f"{v} + 1", f"2 * {v}", f"-{v}", f"{v} - 2"])
            return v
        if kind == "anon":
            return "_"
        return self.const(typ)

    def atom(self, pred: tuple[str, tuple[str, ...]], new: dict | None, anon: bool = True) -> str:
        name, types = pred
        if not types:
            return name
        return f"{name}({', '.join(self.arg(t, new, anon) for t in types)})"

    def positive(self, preds) -> None:
        pred = self.g.pick(preds)
        new: dict[str, str] = {}
        prefix = ""
        if pred[0] == "prev did":
            act = self.g.pick(self.kb.actions)
            if act[1]:
                args = ", ".join(self.arg(t, new) for t in act[1])
                text = f"prev did({act[0]}({args}))"
            else:
                text = f"prev did({act[0]})"
        else:
            if pred[0].startswith("prev "):
                prefix, pred = "prev ", (pred[0][5:], pred[1])
            text = prefix + self.atom(pred, new)
        self.lits.append(text)
        self.scope.update(new)

    def negative(self, preds) -> None:
        pred = self.g.pick(preds)
        if pred[0] == "prev did":
            act = self.g.pick(self.kb.actions)
            args = ", ".join(self.arg(t, None) for t in act[1])
            self.lits.append(f"not prev did({act[0]}({args}))" if act[1] else f"not prev did({act[0]})")
            return
        prefix = ""
        if pred[0].startswith("prev "):
            prefix, pred = "prev ", (pred[0][5:], pred[1])
        self.lits.append("not " + prefix + self.atom(pred, None))

    def int_expr(self) -> str:
        ints = self.bound("int")
        a = self.g.pick(ints)
        kind = self.n(0, 9)
        if kind < 5:
            return a
        other = self.g.pick(ints) if self.g.coin(40) else str(self.g.pick(INTS))
        op = self.g.pick(["+", "-", "*", "/", "\\"])
        return f"{a} {op} {other}"

    def n(self, lo, hi):
        return self.g.n(lo, hi)

    def comparison(self) -> None:
        ints = self.bound("int")
        syms = [v for v, t in self.scope.items() if t != "int"]
        kind = self.n(0, 3)
        if kind <= 1 and ints:
            left = self.int_expr()
            right = self.int_expr() if self.g.coin(40) else self.const("int")
            left, right = (right, left) if self.g.coin(30) else (left, right)
            self.lits.append(f"{left} {self.g.pick(CMP)} {right}")
        elif kind == 2 and syms:
            x = self.g.pick(syms)
            others = [v for v in syms if v != x and compat(self.scope[v], self.scope[x])]
            y = self.g.pick(others) if others and self.g.coin(60) else self.g.pick(SYMS)
            x, y = (y, x) if self.g.coin(30) else (x, y)  # `a = X` as well as `X = a`
            self.lits.append(f"{x} {self.g.pick(['=', '!='])} {y}")
        elif ints:
            v = self.fresh()
            self.lits.append(f"{v} = {self.int_expr()}")
            self.scope[v] = "int"
            self.computed.add(v)

    def aggregate(self, preds) -> None:
        preds = [p for p in preds if p[1] and not p[0].startswith("prev did")]
        if not preds:
            return
        pred = self.g.pick(preds)
        prefix = ""
        if pred[0].startswith("prev "):
            prefix, pred = "prev ", (pred[0][5:], pred[1])
        inner = Clause(self.g, self.kb, {})
        inner.count = 100 + self.count * 10
        new: dict[str, str] = {}
        args = []
        for t in pred[1]:
            if self.bound(t) and self.g.coin(25):  # a global variable of the aggregate
                args.append(self.g.pick(self.bound(t)))
            elif self.g.coin(80):
                v = f"L{self.count}_{len(args)}"
                new[v] = t
                args.append(v)
            else:
                args.append(inner.const(t) if self.g.coin(50) else "_")
        if not new:
            v = f"L{self.count}_x"
            new[v] = pred[1][0]
            args[0] = v
        lit = prefix + f"{pred[0]}({', '.join(args)})"
        extra = ""
        if self.g.coin(25):
            v = self.g.pick(list(new))
            extra = f", {v} != {inner.const(new[v])}" if new[v] != "int" else f", {v} > 0"
        fn = self.g.pick(["count", "sum", "min", "max"])
        ints = [v for v, t in new.items() if t == "int"]
        if fn == "sum" and not ints:
            fn = "count"
        terms = list(new)
        if fn == "sum":
            terms = [ints[0]] + [v for v in new if v != ints[0]]
        elif fn in ("min", "max") and self.g.coin(50):
            terms = [terms[-1]] + terms[:-1]
        agg = f"{fn}{{ {', '.join(terms)} : {lit}{extra} }}"
        if self.g.coin(50):
            v = self.fresh()
            self.lits.append(f"{v} = {agg}")
            self.scope[v] = "int"
        elif self.g.coin(50):
            self.lits.append(f"{agg} {self.g.pick(CMP)} {self.const('int')}")
        else:
            self.lits.append(f"{self.const('int')} {self.g.pick(CMP)} {agg}")  # `lim < count{..}` too

    def body(self, pos_preds, neg_preds, min_pos: int = 1, max_pos: int = 2, extras: int = 2) -> None:
        for _ in range(self.n(min_pos, max_pos)):
            self.positive(pos_preds)
        for _ in range(self.n(0, extras)):
            kind = self.n(0, 9)
            if kind < 4:
                self.negative(neg_preds)
            elif kind < 8:
                self.comparison()
            else:
                self.aggregate(neg_preds)

    def text(self) -> str:
        return ", ".join(self.lits) if self.lits else "true"


class KBGen:
    def __init__(self, g: Gen):
        self.g = g
        self.threshold = g.coin(30)
        self.sub = g.coin(40)
        self.symtypes = ["t0", "t1"] if self.sub else ["t0"]
        self.types = self.symtypes + ["int"]
        self.raws: list[tuple[str, tuple[str, ...]]] = [("r0", ("t0",)), ("r1", ("t0", "int"))]
        for i in range(g.n(0, 2)):
            arity = g.n(0, 2)
            self.raws.append((f"r{i + 2}", tuple(g.pick(self.types) for _ in range(arity))))
        self.field = ("f0", ("t0",))
        self.preds: list[tuple[str, tuple[str, ...]]] = []
        self.actions: list[tuple[str, tuple[str, ...]]] = []
        self.lines: list[str] = []

    def build(self) -> str:
        g = self.g
        L = self.lines
        L.append("kb generated.")
        L.append("type t0.")
        if self.sub:
            L.append("type t1 < t0.")
        for name, types in self.raws:
            L.append(f"raw {name}({', '.join(types)})." if types else f"raw {name}.")
        L.append("primitive cmd(str).")
        if self.threshold:
            L.append(f"threshold lim = {g.n(0, 3)} in [0, 3].")
        # actions first (rule bodies may mention `prev did(...)`)
        n_act = g.n(1, 3)
        acts = []
        for k in range(n_act):
            arity = g.n(0, 2) if k else g.n(1, 2)
            acts.append((f"act{k}", tuple(g.pick(self.types) for _ in range(arity)), g.coin(70)))
        self.actions = [(n, t) for n, t, _ in acts]
        # field + predicates
        base = self.raws
        L.append("field f0(t0) {")
        c = Clause(g, self)
        c.body(base, base, 1, 1, 1)
        head = c.arg("t0", None, anon=False)
        L.append(f"  f0({head}) :- {c.text()}.")
        if g.coin(50):
            c = Clause(g, self)
            c.positive([("prev f0", ("t0",))])
            c.body(base, base, 0, 1, 1)
            L.append(f"  f0({c.arg('t0', None, anon=False)}) :- {c.text()}.")
        L.append("}")
        for i in range(g.n(1, 4)):
            arity = g.n(0, 2) if i else g.n(1, 2)
            name = f"p{i}"
            types = tuple(g.pick(self.types) for _ in range(arity))
            earlier = base + [self.field] + self.preds
            own = (name, types)
            clauses = []
            recursive = g.coin(50) and arity > 0
            for j in range(g.n(1, 3)):
                c = Clause(g, self)
                if j == 0 and g.coin(20):
                    # a fact
                    head = ", ".join(c.const(t) for t in types)
                    clauses.append(f"  {name}({head})." if types else f"  {name}.")
                    continue
                pos = earlier + ([own] if recursive and j > 0 else [])
                neg = earlier + [("prev f0", ("t0",))]
                c.body(pos + [("prev f0", ("t0",))], neg, 1, 2, 2)
                head_args = []
                # no arithmetic into the head of a recursive clause: p(N + 1) :- p(N) never ends
                loops = recursive and j > 0
                for t in types:
                    cands = [v for v in c.bound(t) if not (loops and v in c.computed)]
                    if cands and g.coin(85):
                        v = g.pick(cands)
                        if t == "int" and not loops and g.coin(15):
                            v = f"{v} + 1"
                        head_args.append(v)
                    else:
                        head_args.append(c.const(t))
                head = f"{name}({', '.join(head_args)})" if types else name
                clauses.append(f"  {head} :- {c.text()}.")
            if recursive and g.coin(50) and arity == 2 and types[0] == types[1] and types[0] != "int":
                clauses.append(f"  {name}(X, Z) :- {name}(X, Y), {name}(Y, Z).")
            L.append(f"pred {name}({', '.join(types)}) {{" if types else f"pred {name} {{")
            L.extend(clauses)
            L.append("}")
            self.preds.append(own)
        self.all_preds = self.raws + [self.field] + self.preds
        self.guard_pos = self.all_preds + [("prev f0", ("t0",)), ("prev did", ())]
        self.guard_neg = self.all_preds + [("prev f0", ("t0",)), ("prev did", ())]
        # skills and operators
        for k, (name, types, is_op) in enumerate(acts):
            params = [f"P{i}" for i in range(len(types))]
            sig = ", ".join(f"{p}: {t}" for p, t in zip(params, types))
            template = " ".join([name] + ["{" + p + "}" for p in params])
            if not is_op:
                L.append(f"skill {name}({sig}) = cmd(\"{template}\")." if types else f"skill {name} = cmd(\"{template}\").")
                continue
            c = Clause(g, self, dict(zip(params, types)))
            pre = ""
            if g.coin(70):
                c.body(self.all_preds, self.all_preds, 0, 2, 1)
                if c.lits:
                    pre = f" pre {c.text()}"
            locals_ = [v for v in c.scope if v not in params]
            skill_params = list(zip(params, types))
            skill_args = list(params)
            if locals_ and g.coin(50):
                v = g.pick(locals_)
                skill_params.append(("Q", c.scope[v]))
                skill_args.append(v)
            ssig = ", ".join(f"{p}: {t}" for p, t in skill_params)
            stemp = " ".join([name] + ["{" + p + "}" for p, _ in skill_params])
            L.append(f"skill S{k}({ssig}) = cmd(\"{stemp}\")." if skill_params else f"skill S{k} = cmd(\"{stemp}\").")
            osig = f"({sig})" if types else ""
            sargs = f"({', '.join(skill_args)})" if skill_args else ""
            L.append(f"operator {name}{osig}{pre} skill S{k}{sargs}.")
        # rules
        rules = []
        for i in range(g.n(2, 8)):
            rname = f"R{i}"
            rules.append(rname)
            c = Clause(g, self)
            if g.coin(90):
                c.body(self.guard_pos, self.guard_neg, 1, 2, 2)
            when = f" when {c.text()}" if c.lits or g.coin(50) else ""
            L.append(f"rule {rname} priority {g.pick(PRIORITIES)}{when} do {self.action(c)}.")
        recoveries = []
        if g.coin(50):
            c = Clause(g, self)
            c.body(self.guard_pos, self.guard_neg, 1, 2, 1)
            prio = f" priority {g.pick(PRIORITIES + [1000])}" if g.coin(70) else ""
            if g.coin(50):
                target = f"do {self.action(c)}"
            else:
                target = g.pick(rules + (["Rec0"] if g.coin(30) else []))
            protect = ""
            if g.coin(50):
                names = sorted({g.pick(rules + ["Rec0"]) for _ in range(g.n(1, 2))})
                protect = " protect " + ", ".join(names)
            L.append(f"monitor M0{prio} when {c.text()} recover {target}{protect}.")
            c = Clause(g, self)
            c.body(self.guard_pos, self.guard_neg, 1, 2, 1)
            L.append(f"recovery Rec0 for M0 priority {g.pick(PRIORITIES)} when {c.text()} do {self.action(c)}.")
            recoveries.append("Rec0")
        if g.coin(50):
            c = Clause(g, self)
            c.positive([("r0", ("t0",)), ("r1", ("t0", "int"))])
            tv = [v for v, t in c.scope.items() if t == "t0"]
            if not tv:
                c.lits[-1] = "r0(X1)"
                c.scope = {"X1": "t0"}
                tv = ["X1"]
            param = tv[0]
            c.body(self.all_preds, self.all_preds, 0, 1, 1)
            prio = f" priority {g.pick(PRIORITIES)}" if g.coin(70) else ""
            L.append(f"task tk0({param}: t0){prio} when {c.text()}")
            for s in range(g.n(1, 3)):
                sc = Clause(g, self, {param: "t0"})
                if g.coin(50):
                    target = g.pick(rules)
                else:
                    target = f"do {self.action(sc, params_only=True)}"
                until = ""
                if g.coin(75):
                    sc.body(self.all_preds, self.all_preds, 1, 1, 1)
                    until = f" until {sc.text()}"
                L.append(f"  step s{s} : {target}{until}")
            dc = Clause(g, self, {param: "t0"})
            dc.body(self.all_preds, self.all_preds, 1, 1, 1)
            L.append(f"  done {dc.text()}.")
        return "\n".join(L) + "\n"

    def action(self, c: Clause, params_only: bool = False) -> str:
        name, types = self.g.pick(self.actions)
        if not types:
            return name
        args = []
        for t in types:
            cands = c.bound(t)
            if cands and self.g.coin(80):
                args.append(self.g.pick(cands))
            else:
                args.append(c.const(t))
        return f"{name}({', '.join(args)})"


def universe(t: str) -> list:
    return list(INTS) if t == "int" else list(SYMS)


def random_state(kbgen: KBGen, rnd: random.Random) -> State:
    import itertools

    facts = []
    density = rnd.choice([0.15, 0.3, 0.5])
    for name, types in kbgen.raws:
        for combo in itertools.product(*[universe(t) for t in types]):
            if rnd.random() < density:
                facts.append((name, *combo))
    prev = [("f0", s) for s in SYMS if rnd.random() < 0.4]
    if rnd.random() < 0.6:
        name, types = rnd.choice(kbgen.actions)
        prev.append(("did", [name, *[rnd.choice(universe(t)) for t in types]] if types else name))
    return State.of(facts, prev)


# ------------------------------------------------------------------ checks

INTERNAL = [
    (re.compile(r"monitor (#\d+|\w+) triggered\Z"), "trig"),
    (re.compile(r"monitor #(\d+) suppressed"), "supp"),
    (re.compile(r"step (\w+) of task (\w+) is current\Z"), "on"),
    (re.compile(r"task (\w+)(\(.*\))? is at step (\w+)\Z"), "cur"),
    (re.compile(r"task (\w+)(\(.*\))? is active\Z"), "task"),
    (re.compile(r"task (\w+)(\(.*\))? is done\Z"), "tdone"),
    (re.compile(r"step (\w+) of task (\w+)(\(.*\))? is done\Z"), "sdone"),
    (re.compile(r"candidate #(\d+) proposes (.*)\Z"), "fires"),
]


def _args_text(args: tuple) -> str:
    return "(" + ", ".join(format_value(a) for a in args) + ")" if args else ""


def internal_holds(kind: str, m: re.Match, model, checked, engine_candidates, fired) -> bool | None:
    """Whether an internal (L5/L7) proof node holds in the reference's model; None if unknown."""
    if kind in ("trig", "supp"):
        g = m.group(1)
        name = list(checked.monitors)[int(g[1:])] if g.startswith("#") else g
        return name in (model.triggered if kind == "trig" else model.suppressed)
    if kind == "on":
        step, task = m.group(1), m.group(2)
        return any(cur == step for _d, cur, _s in model.tasks.get(task, {}).values())
    if kind in ("cur", "task", "tdone"):
        task, args = m.group(1), m.group(2) or ""
        for inst, (done, cur, _s) in model.tasks.get(task, {}).items():
            if _args_text(inst) == args:
                return {"cur": cur == (m.group(3) if kind == "cur" else None), "task": True, "tdone": done}[kind]
        return False
    if kind == "fires":
        cand = engine_candidates[int(m.group(1))]
        return any(k == cand.key and a == m.group(2) for k, a, _p in fired)
    if kind == "sdone":
        step, task, args = m.group(1), m.group(2), m.group(3) or ""
        return any(_args_text(inst) == args and step in sd for inst, (_d, _c, sd) in model.tasks.get(task, {}).items())
    return None


def compare(engine: Engine, ref: ReferenceInterpreter, state: State, kb, stats: Counter, text: str) -> None:
    where = f"\nKB:\n{text}\nstate: {state.to_json()}"
    try:
        d = engine.decide(state, why_not=True)  # why_not also reports the whole fired list
    except Exception as e:
        raise AssertionError(f"the engine raised {type(e).__name__}: {e}{where}") from e
    try:
        r = ref.decide(state)
    except Exception as e:
        raise AssertionError(f"the reference raised {type(e).__name__}: {e}{where}") from e
    ctx = f"\nKB:\n{text}\nstate: {state.to_json()}\nengine: {d.status} {d.action} {d.rule_key} {d.fired}\nreference: {r.status} {r.action} {r.rule_key} {r.fired}"
    assert d.status == r.status, ctx
    assert d.action == r.action, ctx
    assert d.rule_key == r.rule_key, ctx
    assert list(d.fired) == list(r.fired), ctx
    plain = engine.decide(state)
    assert (plain.status, plain.action, plain.rule_key) == (d.status, d.action, d.rule_key), ctx
    fm = ref.decide(state, full=False)
    assert (fm.status, fm.action, fm.rule_key) == (r.status, r.action, r.rule_key), ctx
    assert trace_within_kb(d, kb) == [], ctx
    stats[d.status] += 1
    if d.rule_key:
        stats["won:" + d.rule_key.split(".")[1]] += 1
    if d.trace is None:
        return
    atoms = r.model.atom_strings()
    assert r.atoms <= atoms, ctx
    for node in d.trace.walk():
        if node.kind not in ("derived", "fact", "prev"):
            continue
        if node.text in atoms:
            stats["proof_atoms"] += 1
            continue
        for rx, kind in INTERNAL:
            m = rx.match(node.text)
            if m:
                ok = internal_holds(kind, m, r.model, engine.checked, engine.candidates, r.fired)
                if ok is None:
                    stats["internal_unchecked"] += 1
                else:
                    assert ok, f"internal proof node {node.text!r} [{node.key}] is false in the reference" + ctx
                    stats["internal_checked"] += 1
                break
        else:
            raise AssertionError(f"proof node {node.text!r} [{node.key}, {node.kind}] is not true in the reference model" + ctx)


# ------------------------------------------------------------------ the test


def test_engine_matches_reference():
    stats: Counter = Counter()
    started = time.perf_counter()

    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        derandomize=not RANDOM,
        database=None,
        phases=[Phase.explicit, Phase.generate] if NO_SHRINK else list(Phase),
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )
    @given(st.data())
    def prop(data):
        g = Gen(data)
        kbgen = KBGen(g)
        text = kbgen.build()
        stats["generated"] += 1
        try:
            kb = kb_from_text(text, "<generated>")
            checked = check(kb)
        except KBSyntaxError as e:
            raise AssertionError(f"the generator wrote text that does not parse:\n{text}\n{e}")
        except KBTypeError as e:
            stats["rejected"] += 1
            codes = Counter(d.code for d in e.diagnostics if d.severity == "error")
            stats.update(f"rejected:{c}" for c in codes)
            assume(False)
            return
        stats["valid"] += 1
        for feature in ("monitor", "recovery", "task", "count{", "sum{", "min{", "max{", "prev did", " pre ", "Q: "):
            stats["kb:" + feature.strip(" {:")] += feature in text
        stats["kb:recursive"] += any(re.search(rf"^  {p}\(.*:-.*\b{p}\(", text, re.M) for p, _ in kbgen.preds)
        engine = Engine(checked, cache_size=0)
        ref = ReferenceInterpreter(checked)
        rnd = random.Random(g.n(0, 2**31))
        for _ in range(STATES_PER_KB):
            compare(engine, ref, random_state(kbgen, rnd), kb, stats, text)
            stats["states"] += 1

    prop()
    elapsed = time.perf_counter() - started
    print(f"\nreference equivalence: {dict(sorted(stats.items()))} in {elapsed:.1f}s")
    assert stats["generated"] > 0
    ratio = stats["valid"] / stats["generated"]
    assert ratio >= MIN_VALID_RATIO, f"only {ratio:.0%} of the generated KBs pass the checker: {stats}"
    assert stats["action"] > 0 and stats["states"] >= EXAMPLES * STATES_PER_KB * 0.5


# ------------------------------------------------------------------ fixed regressions

REGRESSIONS = {
    "protect_recovery": (
        """
type t0.
raw r0(t0).
primitive cmd(str).
skill act0(P0: t0) = cmd("act0 {P0}").
skill idle = cmd("idle").
rule R0 priority 10 when r0(X) do act0(X).
monitor M0 priority 90 when r0(X) recover do idle protect Rec0.
recovery Rec0 for M0 priority 20 when r0(X) do act0(X).
""",
        [("r0", "a")],
    ),
    # an aggregate's global variable is bound by a later positive literal (operator pre inlined)
    "aggregate_global_bound_later": (
        """
type t0.
raw r0(t0).
raw r1(t0, int).
primitive cmd(str).
skill S0(Q: int) = cmd("go {Q}").
operator go pre N = sum{ M : r1(X, M) }, r0(X) skill S0(N).
rule R priority 1 do go.
""",
        [("r0", "a"), ("r1", "a", 3), ("r1", "b", 1)],
    ),
    # a variable bound only through arithmetic in a positive literal (`V + 1`)
    "positive_literal_arithmetic": (
        """
type t0.
raw r1(t0, int).
primitive cmd(str).
skill go = cmd("go").
pred f0(t0) { f0(a) :- r1(X, N + 1), r1(X, 2 * M), N != M. }
rule R priority 1 when f0(a) do go.
""",
        [("r1", "c", 3), ("r1", "c", 4)],
    ),
    # rules-as-data templates must not lift the constant of `V - 2` into a table column:
    # clingo cannot solve `p(V1, V2 - C3)` for V2 (it raised RuntimeError: unsafe variables)
    "template_keeps_arithmetic_constants": (
        """
type t0.
raw r0(t0).
raw r3.
primitive cmd(str).
pred p0(t0, int) { p0(a, 2). }
skill S0(P0: t0) = cmd("act0 {P0}").
operator act0(P0: t0) pre p0(X, N - 2) skill S0(P0).
rule R0 priority 20 when r3 do act0(c).
rule R1 priority 10 when r3 do act0(a).
""",
        [("r0", "a"), ("r3",)],
    ),
}


@pytest.mark.parametrize("name", sorted(REGRESSIONS))
def test_regressions(name):
    text, facts = REGRESSIONS[name]
    kb = kb_from_text(text)
    checked = check(kb)
    compare(Engine(checked), ReferenceInterpreter(checked), State.of(facts), kb, Counter(), text)


def test_value_formatting_matches_clingo():
    import clingo

    for v in [3, -2, "kitchen", "a b", 'q"x\\y\nz', ("f", "a", -1, ("g", "b")), "k_x", ["craft", "oak plank"]]:
        ref = value_from_state(v)
        from kintsugi.engine import value_to_symbol

        assert format_value(ref) == str(value_to_symbol(v if not isinstance(v, list) else tuple(v)))
    assert clingo  # ordering helper is clingo's
