"""Checker, part 3: whole-KB analyses: stratification (no cycle through negation or an
aggregate), recursion that can grow without bound, and reachability of rules.

Mixed into :class:`kintsugi.checker.Checker`.
"""

from __future__ import annotations

from . import ir
from .check_tables import BUILTIN_DERIVED
from .check_types import _body_deps
from .graphs import components


class StrataMixin:
    # ------------------------------------------------------------ whole KB
    def stratification(self) -> None:
        """Report cycles through negation or aggregates among defined predicates."""
        edges: dict[str, list[tuple[str, bool, ir.Literal]]] = {}
        for pred, clauses in self.clauses_of.items():
            out = edges.setdefault(pred, [])
            for c in clauses:
                for lit, neg in _body_deps(c.body):
                    if lit.atom.pred in self.clauses_of or lit.atom.pred in BUILTIN_DERIVED:
                        out.append((lit.atom.pred, neg, lit))
        # failed_effect(Op) is compiled from every operator's effects, through negation
        effect_deps = edges.setdefault("failed_effect", [])
        for op in self.operators.values():
            for lit in op.eff:
                if isinstance(lit, ir.AtomLit) and lit.atom.pred in self.clauses_of:
                    effect_deps.append((lit.atom.pred, True, lit))
        comp: dict[str, int] = {}
        for n, members in enumerate(components(sorted(edges), lambda v: (w for w, _neg, _lit in edges.get(v, ())))):
            for w in members:
                comp[w] = n
        for pred in sorted(edges):
            for w, neg, lit in edges[pred]:
                if neg and comp.get(w) == comp.get(pred):
                    self.err(
                        "non-stratified",
                        f"{pred} depends on {'not ' if isinstance(lit, ir.AtomLit) and lit.negated else 'an aggregate over '}{w}, "
                        f"which depends on {pred} again: negation must be stratified",
                        lit.span,
                        key=self.sigs[pred].key,
                    )
        self.unbounded_recursion(comp)

    def unbounded_recursion(self, comp: dict[str, int]) -> None:
        """A recursive clause whose head builds a new term out of a value that feeds back
        through the recursion makes the grounder build infinitely many atoms:

        * a number (``p(N + 1) :- p(N).``) unless the body bounds the variable in the
          direction the head moves it (``N < 20`` for ``N + 1``, ``N > 0`` for ``N - 1``;
          both bounds when the direction is unknown, e.g. ``K * N``);
        * a compound term (``p(f(X)) :- p(X).``), which nests one level deeper each round.

        A warning in a KB (recursion over a finite acyclic relation, e.g. a recipe tree,
        terminates); the applier refuses edits that introduce one."""
        for pred, clauses in self.clauses_of.items():
            for c in clauses:
                rec = [
                    l for l in c.body
                    if isinstance(l, ir.AtomLit) and not l.negated and not l.prev and l.atom.pred in comp and comp.get(l.atom.pred) == comp.get(pred)
                ]
                if not rec:
                    continue
                fed = {v.name for l in rec for a in l.atom.args for v in ir.term_vars(a)}
                for _ in range(3):  # N = M + 1 with M fed back feeds N too
                    for l in c.body:
                        if isinstance(l, ir.Cmp) and l.op == "=":
                            for a, b in ((l.left, l.right), (l.right, l.left)):
                                if isinstance(a, ir.Var) and {v.name for v in ir.term_vars(b)} & fed:
                                    fed.add(a.name)
                defs = {
                    a.name: b for l in c.body if isinstance(l, ir.Cmp) and l.op == "="
                    for a, b in ((l.left, l.right), (l.right, l.left)) if isinstance(a, ir.Var) and isinstance(b, (ir.BinOp, ir.Func))
                }
                for arg in c.head.args:
                    if isinstance(arg, ir.Var) and arg.name in defs:  # p(M) :- p(N), M = N + 1.
                        problem = self._growth(defs[arg.name], c.body, fed, alias=arg.name)
                    else:
                        problem = self._growth(arg, c.body, fed)
                    if problem:
                        self.key = self.sigs[pred].key
                        self.warn("unbounded-recursion", f"{pred} is recursive and {problem}", arg.span if arg.span.line else c.span)
                        break

    def _growth(self, t: ir.Term, body, fed: set[str], alias: str | None = None) -> str:
        """'' when head argument ``t`` (or the variable ``alias`` it is assigned to) cannot
        grow without bound, else why it can."""
        if isinstance(t, ir.Func):
            grown = sorted({v.name for v in ir.term_vars(t)} & fed)
            if grown:
                return (
                    f"builds the compound term {t.dsl()} out of {', '.join(grown)} in its head: each round nests it one "
                    "level deeper, so the grounder builds infinitely many atoms"
                )
            return ""
        if not isinstance(t, (ir.BinOp, ir.Neg)) or isinstance(t, ir.Neg) and isinstance(t.term, ir.Var):
            return ""
        for var in sorted({v.name for v in ir.term_vars(t)} & fed):
            way = self._direction(t, var)
            up, down = self._bounds(body, var)
            if alias is not None:
                up2, down2 = self._bounds(body, alias)
                up, down = up or up2, down or down2
            need = {"up": ("upper", up), "down": ("lower", down)}
            if way in need and not need[way][1]:
                other = " (the body bounds it from the other side only)" if (down if way == "up" else up) else ""
                return (
                    f"computes {t.dsl()} in its head, which moves {var} {way} with no {need[way][0]} bound on {var}{other}: "
                    f"the grounder builds infinitely many atoms; bound it, e.g. {var} {'< 50' if way == 'up' else '> 0'}"
                )
            if way == "both" and not (up and down):
                return (
                    f"computes {t.dsl()} in its head, which can move {var} either way, and the body does not bound {var} "
                    f"from both sides: the grounder may build infinitely many atoms; bound it, e.g. 0 <= {var}, {var} < 50"
                )
        return ""

    def _direction(self, t: ir.Term, var: str) -> str:
        """Which way head term ``t`` moves ``var`` each round: up, down or both (unknown)."""

        def const(x) -> int | None:
            if isinstance(x, ir.Int):
                return x.value
            if isinstance(x, ir.Const) and x.name in self.thresholds:
                return self.thresholds[x.name]
            if isinstance(x, ir.Neg):
                v = const(x.term)
                return None if v is None else -v
            return None

        if isinstance(t, ir.BinOp) and t.op in ("+", "-"):
            if isinstance(t.left, ir.Var) and t.left.name == var and const(t.right) is not None:
                k = const(t.right) * (1 if t.op == "+" else -1)
                return "up" if k > 0 else "down" if k < 0 else "none"
            if t.op == "+" and isinstance(t.right, ir.Var) and t.right.name == var and const(t.left) is not None:
                k = const(t.left)
                return "up" if k > 0 else "down" if k < 0 else "none"
        return "both"

    @staticmethod
    def _bounds(body, var: str) -> tuple[bool, bool]:
        """(has an upper bound, has a lower bound) on ``var`` among the body's comparisons."""
        up = down = False
        for l in body:
            if not isinstance(l, ir.Cmp) or l.op not in ("<", "<=", ">", ">="):
                continue
            left = var in {v.name for v in ir.term_vars(l.left)}
            right = var in {v.name for v in ir.term_vars(l.right)}
            if left == right:
                continue
            small_side_has_var = left if l.op in ("<", "<=") else right
            if small_side_has_var:
                up = True
            else:
                down = True
        return up, down

    def reachability(self) -> None:
        derivable = {n for n, s in self.sigs.items() if s.kind in ("raw", "builtin")}
        if any(op.eff for op in self.operators.values()):
            derivable |= set(BUILTIN_DERIVED)
        derivable |= {n for n, cl in self.clauses_of.items() if cl}
        for r in list(self.rules.values()) + list(self.recoveries.values()):
            self.key = r.key
            for lit in r.guard:
                if isinstance(lit, ir.AtomLit) and not lit.negated and lit.atom.pred in self.sigs and lit.atom.pred not in derivable:
                    self.warn("unreachable", f"rule {r.name} can never fire: {lit.atom.pred} has no clauses", lit.span)
        seen: dict[tuple, str] = {}
        for r in sorted(self.rules.values(), key=lambda r: -r.priority):
            sig = (ir.body_dsl(r.guard), r.action.dsl())
            if sig in seen:
                self.key = r.key
                self.warn("unreachable", f"rule {r.name} has the same guard and action as {seen[sig]} and never wins", r.span)
            else:
                seen[sig] = r.name
        for name, m in self.monitors.items():
            pass
