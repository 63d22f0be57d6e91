"""A generator of small random KBs as DSL text, driven by hypothesis draws.

Type-directed, so most KBs it writes pass the checker: typed raw facts, a field, recursive
and stratified predicates with negation, comparisons, arithmetic and aggregates, operators
with preconditions, rules with tied priorities, monitors, recovery rules and task schemas.
Every choice is a hypothesis draw whose simplest value is 0, so failures shrink to small
KBs. :func:`kintsugi.testing.kbs` is the public strategy over it.
"""

from __future__ import annotations

from hypothesis import strategies as st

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


