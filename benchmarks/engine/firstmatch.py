"""A first-match pure-Python interpreter: the engine bench's lower-bound baseline.

``FirstMatch(checked).decide(facts) -> (rule_key, action_text) | None``

It evaluates the same checked KB the engine runs, the way a hand-written policy would:
rules are tried in priority order (higher first, then declaration order); a rule's
guard and its operator's precondition are matched by backtracking over the state's
facts (indexed on the first bound argument); derived predicates are computed on first
use; the first rule with an instance wins, its smallest action in clingo's order. No
proof, no fields, no why-not. It covers what the synthetic KBs use (relations, negation,
comparisons, arithmetic, thresholds, operators, rules) and refuses monitors, tasks and
aggregates: it is a timing baseline, not a second engine.
"""

from __future__ import annotations

from kintsugi import ir
from kintsugi.checker import Checked


def _key(v) -> tuple:
    if type(v) is int:
        return (1, v)
    if type(v) is str:
        return (2, v)
    return (4, len(v) - 1, v[0], tuple(_key(x) for x in v[1:]))


class FirstMatch:
    def __init__(self, checked: Checked) -> None:
        if checked.monitors or checked.tasks or checked.recoveries:
            raise NotImplementedError("the first-match baseline covers rules, operators and relations only")
        self.c = checked
        self.thr = {("const", n): ir.Int(v) for n, v in checked.thresholds.items()}
        self.defs: dict[str, list[ir.Clause]] = {}
        for e in checked.kb.entries:
            if isinstance(e, ir.Relation):
                self.defs[e.name] = [ir.Clause(ir.substitute_atom(cl.head, self.thr), ir.substitute_body(cl.body, self.thr)) for cl in e.clauses]
        order = {e.key: i for i, e in enumerate(checked.kb.entries)}
        self.rules = []
        for r in sorted(checked.rules.values(), key=lambda r: (-r.priority, order[r.key])):
            body = list(ir.substitute_body(r.guard, self.thr))
            op = checked.operators.get(r.action.name)
            if op is not None:
                sub = {p.var: a for p, a in zip(op.params, r.action.args)}
                body += list(ir.substitute_body(ir.substitute_body(op.pre, sub), self.thr))
            self.rules.append((r.key, r.action, body))

    # ---------------------------------------------------------- evaluation
    def decide(self, facts) -> tuple[str, str] | None:
        self.rel: dict[str, list[tuple]] = {}
        self.idx: dict[tuple, dict] = {}
        for f in facts:
            self.rel.setdefault(f[0], []).append(tuple(f[1:]))
        for key, action, body in self.rules:
            best = None
            for env in self._solve(body, 0, {}):
                act = tuple(self._val(a, env) for a in action.args)
                if best is None or [_key(v) for v in act] < [_key(v) for v in best]:
                    best = act
            if best is not None:
                return key, action.name + (f"({','.join(map(str, best))})" if best else "")
        return None

    def _tuples(self, pred: str) -> list[tuple]:
        got = self.rel.get(pred)
        if got is None:
            got = self.rel[pred] = []
            seen: set = set()
            clauses = self.defs.get(pred, [])
            while True:  # naive fixpoint (one round when not recursive)
                grew = False
                for cl in clauses:
                    for env in self._solve(list(cl.body), 0, {}):
                        t = tuple(self._val(a, env) for a in cl.head.args)
                        if t not in seen:
                            seen.add(t)
                            got.append(t)
                            grew = True
                if not grew or not any(l.atom.pred == pred for cl in clauses for l in cl.body if isinstance(l, ir.AtomLit)):
                    break
        return got

    def _first_index(self, pred: str, v) -> list[tuple]:
        idx = self.idx.get((pred, 0))
        if idx is None:
            idx = self.idx[(pred, 0)] = {}
            for t in self._tuples(pred):
                idx.setdefault(t[0], []).append(t)
        return idx.get(v, [])

    def _solve(self, body: list, i: int, env: dict):
        if i == len(body):
            yield env
            return
        l = body[i]
        if isinstance(l, ir.TrueLit):
            yield from self._solve(body, i + 1, env)
        elif isinstance(l, ir.Cmp):
            a, b = self._val(l.left, env), self._val(l.right, env)
            if l.op == "=" and isinstance(l.left, ir.Var) and a is None:
                yield from self._solve(body, i + 1, {**env, l.left.name: b})
            elif a is not None and b is not None and _cmp(l.op, a, b):
                yield from self._solve(body, i + 1, env)
        elif l.negated:
            if not any(True for _ in self._match_atom(l.atom, env)):
                yield from self._solve(body, i + 1, env)
        else:
            for e in self._match_atom(l.atom, env):
                yield from self._solve(body, i + 1, e)

    def _match_atom(self, atom: ir.Atom, env: dict):
        args = atom.args
        first = self._val(args[0], env) if args else None
        rows = self._first_index(atom.pred, first) if first is not None else self._tuples(atom.pred)
        for t in rows:
            e = env
            ok = True
            for a, v in zip(args, t):
                if isinstance(a, ir.Var):
                    if a.anonymous:
                        continue
                    have = e.get(a.name)
                    if have is None:
                        e = {**e, a.name: v}
                    elif have != v:
                        ok = False
                        break
                elif self._val(a, e) != v:
                    ok = False
                    break
            if ok:
                yield e

    def _val(self, t: ir.Term, env: dict):
        if isinstance(t, ir.Var):
            return env.get(t.name)
        if isinstance(t, ir.Int):
            return t.value
        if isinstance(t, ir.Const):
            return t.name
        if isinstance(t, ir.BinOp):
            a, b = self._val(t.left, env), self._val(t.right, env)
            if type(a) is not int or type(b) is not int:
                return None
            return a + b if t.op == "+" else a - b if t.op == "-" else a * b if t.op == "*" else None
        raise NotImplementedError(f"term {t.dsl()}")


def _cmp(op: str, a, b) -> bool:
    if op == "=":
        return a == b
    if op == "!=":
        return a != b
    ka, kb = _key(a), _key(b)
    return ka < kb if op == "<" else ka <= kb if op == "<=" else ka > kb if op == ">" else ka >= kb
