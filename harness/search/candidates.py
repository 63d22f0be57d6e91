"""Candidate KBDiffs from failure sites, over the closed operation vocabulary.

A *site* is a failure point re-decided with the current KB: the rule that fired there,
the other rules whose guards held (``Decision.fired``) and the higher-priority rules that
did not fire with the literal that blocked each (``Decision.why_not``). Candidates come in
ranks (lower first); within a rank, in the order the evidence names them:

-1. a threshold the editor is moving one way (its last move that way was accepted, or was a
   rejected half-way move: then the quarter-way one), moved further that way;
0. the literal that blocked a higher rule dropped; a comparison of the rules/predicates at
   the site inverted, and of the predicates of an L7 ``done`` condition that held there (a
   task ended at the site of a failed episode);
1. priority changes between the rule that fired and the rules that also held; guard literals
   added to the rule that fired (predicates of the KB whose argument types unify with the
   rule's variables); thresholds the failing decisions read, directly (the entries at the
   site) or through the dependency graph (predicates, targets, fields, the operator taken and
   its skill; :func:`reachable_thresholds`), moved: half and a quarter of the way to each
   bound, +-1, +-2, the bounds, then the rest of the pattern (thresholds round-robin);
   comparisons of the derived predicates those decisions depend on through that graph inverted;
2. the other guard literals of blocked rules dropped; every other threshold moved;
3. a monitor added: an integer field or predicate against a threshold (unused thresholds
   first), recovering through an existing rule; a monitor whose trigger holds at an
   invalid-action site recovering with an operator's action;
4. new L4 rules: an operator's action, a guard of one literal binding every parameter,
   slotted just above the rule that fired;
5. the same with a second connected literal; adjacent L7 steps swapped.

Clause edits of the L0/L1 relations the failing decisions depend on (a literal added or
dropped, a carry-over clause dropped; :mod:`.clauses`): last in rank 0 for an L0 field that
holds at a failure point where no rule fires and is read under ``not`` (a belief that blocks
every rule by holding), else in rank 5. L2 ontology facts for a constant the failure states
show and no L2 fact mentions (:mod:`.ontology`): rank ``ontology.RANK`` (4).

A monitor takes the rule edits above (its trigger is its guard, edited with
``modify_rule_guard``; its priority with ``modify_priority``: :class:`MonitorView`) one rank
later than a rule, and at rank 2 at the earliest: a monitor is blocked by its trigger almost
everywhere, and its edits would otherwise take the rounds of the rules' own.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, replace
from itertools import product

from kintsugi import ir
from kintsugi.whynot import task_done_text

from . import ontology
from .clauses import clause_edits
from .vocab import Candidate, Site, _compatible, _diff, _fillings, _guard_text, _rewrite, round_robin, signatures, var_types

NEGATE = {"<": ">=", ">=": "<", ">": "<=", "<=": ">", "=": "!=", "!=": "="}
REVERSE = {"<": ">", ">": "<", "<=": ">=", ">=": "<="}


def _flips(op: str) -> list[str]:
    """A comparison negated, and (for an ordering) reversed."""
    return [NEGATE[op]] + ([REVERSE[op]] if op in REVERSE else [])
MAX_LITERAL_ADDS = 160
#: kinds of edit that also apply to a monitor (as to a rule); on a monitor they rank lower
MONITOR_EDITS = ("guard_drop", "guard_add", "cmp_invert", "priority")
MAX_RULES = 200


# ------------------------------------------------------------------ helpers


def _cmp_lits(lits):
    return [i for i, l in enumerate(lits) if isinstance(l, ir.Cmp)]


def _thresholds_in(entry, names: set[str]) -> set[str]:
    text = entry.dsl()
    return {n for n in names if n in text}


def pattern_values(t: ir.Threshold) -> list[int]:
    """Pattern search around the current value: +-1, +-2, +-4, ... within bounds, then the bounds."""
    vals: list[int] = []
    d = 1
    while d <= max(1, t.hi - t.lo):
        for v in (t.value + d, t.value - d):
            if t.lo <= v <= t.hi and v != t.value and v not in vals:
                vals.append(v)
        d *= 2
    for v in (t.lo, t.hi):
        if v != t.value and v not in vals:
            vals.append(v)
    return vals


def _trace_keys(node, out: set[str]) -> None:
    if node is None:
        return
    if getattr(node, "key", None):
        out.add(node.key)
    for c in getattr(node, "children", ()):
        _trace_keys(c, out)


@dataclass(frozen=True)
class MonitorView:
    """A monitor seen as a rule for guard and priority edits: its trigger is the guard
    (``modify_rule_guard`` replaces it), its recovery action the action (none when it recovers
    through a rule: the trigger then binds no action variable)."""

    key: str
    name: str
    guard: tuple
    action: ir.Action
    priority: int


def _editable(kb: ir.KB, key: str | None):
    """The rule, recovery rule or monitor (as a :class:`MonitorView`) named by ``key``."""
    e = kb.get(key) if key else None
    if isinstance(e, ir.Monitor):
        action = e.recover_action if e.recover_action is not None else ir.Action(str(e.recover_rule).lower(), ())
        return MonitorView(e.key, e.name, tuple(e.trigger), action, e.effective_priority)
    return e if isinstance(e, (ir.Rule, ir.Recovery)) else None


def _camel(name: str) -> str:
    return "".join(p.capitalize() for p in name.split("_") if p)


# ------------------------------------------------------------------ generators


def generate(kb: ir.KB, sites: list[Site], directions: dict[str, int] | None = None) -> list[Candidate]:
    """Candidates in rank order. ``directions``: threshold key -> +1/-1, the way the editor's last
    accepted move of that threshold went (its moves that way come first)."""
    sig = signatures(kb)
    thresholds = {e.name: e for e in kb.by_kind("threshold")}
    out: list[Candidate] = []
    winners: list = []
    blocked: list[tuple] = []  # (rule entry, blocked literal text)
    mentioned_keys: set[str] = set()
    done_tasks: set[str] = set()
    for s in sites:
        d = s.decision
        w = _editable(kb, d.rule_key)
        if w is not None and w not in winners:
            winners.append(w)
        if d.rule_key:
            mentioned_keys.add(d.rule_key)
        _trace_keys(d.trace, mentioned_keys)
        for wn in d.why_not:
            # a task whose done condition held in a failed episode: the condition's predicates
            # decide the failure as directly as a blocking literal does
            done_tasks.update(f.key for f in wn.failures if f.kind == "gate" and isinstance(task := kb.get(f.key), ir.Task) and f.text == task_done_text(task.name))
            r = _editable(kb, wn.key)
            if r is not None and (r, wn.literal) not in blocked:
                blocked.append((r, wn.literal))
            mentioned_keys.add(wn.key)
            if wn.literal_key:
                mentioned_keys.add(wn.literal_key)
    mentioned = [kb.get(k) for k in sorted(mentioned_keys) if kb.get(k) is not None]
    hot_thresholds: list[str] = []
    for e in mentioned:
        for n in sorted(_thresholds_in(e, set(thresholds))):
            if n not in hot_thresholds:
                hot_thresholds.append(n)
    # thresholds the failing decisions read indirectly: through the predicates, targets and
    # fields their rules use, the operator of the action taken and its skill (nearest first)
    ops = [f"L3.operator.{s.decision.action.split('(')[0]}" for s in sites if s.decision.action]
    reach = reachable(kb, [e.key for e in mentioned] + ops)
    reached = [n for n in reachable_thresholds(kb, (), reach) if n not in hot_thresholds]
    # derived predicates the failing decisions depend on without naming them (e.g. a predicate
    # under a negated literal of a blocked rule's guard), nearest first
    deeper = [e for _d, e in reach if e.key not in mentioned_keys and isinstance(e, ir.Relation) and e.kind in ("pred", "ground", "field")]
    directions = directions or {}
    # a threshold whose last accepted move went one way continues that way first (pattern search)
    going = [n for n in thresholds if thresholds[n].key in directions]

    # rank 0: the blocking literal dropped, comparisons inverted, thresholds of the site moved
    # (a monitor is blocked by its trigger almost everywhere: its edits rank lower, see the end)
    for r, text in blocked:
        for i, l in enumerate(r.guard):
            if l.dsl() == text or _loose(l.dsl()) == _loose(text):
                out.append(Candidate(0, "guard_drop", _diff("modify_rule_guard", r.key, "guard", _guard_text(r.guard[:i] + r.guard[i + 1 :]), f"drop {l.dsl()} that blocked {r.name}")))
    for r in [r for r, _ in blocked] + winners:
        for i in _cmp_lits(r.guard):
            l = r.guard[i]
            for op in _flips(l.op):
                flipped = ir.Cmp(op, l.left, l.right)
                out.append(Candidate(0, "cmp_invert", _diff("modify_rule_guard", r.key, "guard", _guard_text(r.guard[:i] + (flipped,) + r.guard[i + 1 :]), f"invert {l.dsl()} in {r.name} ({op})")))
    for e in mentioned + _done_relations(kb, sorted(done_tasks)):
        if isinstance(e, ir.Relation) and e.kind in ("pred", "ground", "field"):
            out += _pred_cmp_inversions(e)
    out += _interleaved_moves([thresholds[n] for n in going], -1, directions)
    out += _interleaved_moves([thresholds[n] for n in hot_thresholds + reached if n not in going], 1, directions)

    for e in deeper:
        out += _pred_cmp_inversions(e, 1)

    # rank 1: priorities between the winner and the rules that also held
    for s in sites:
        out += _priority_moves(kb, s)

    # rank 1: literals added to the winner; rank 2: other literals of blocked rules dropped, other thresholds
    for w in winners:
        out += _literal_adds(kb, w, sig)[:MAX_LITERAL_ADDS]
    for r, _text in blocked:
        for i, l in enumerate(r.guard):
            out.append(Candidate(2, "guard_drop", _diff("modify_rule_guard", r.key, "guard", _guard_text(r.guard[:i] + r.guard[i + 1 :]), f"drop {l.dsl()} from {r.name}")))
    out += _interleaved_moves([t for n, t in thresholds.items() if n not in hot_thresholds and n not in reached and n not in going], 2, directions)
    for e in kb.entries:  # comparisons of the other derived predicates
        if isinstance(e, ir.Relation) and e.kind in ("pred", "ground", "field") and e.key not in mentioned_keys and e not in deeper:
            out += _pred_cmp_inversions(e, 2)

    # clause edits of the derived relations those decisions depend on: rank 0 for a field that
    # holds where no rule fires and blocks a derivation by holding, else rank 5 (:mod:`.clauses`)

    out += clause_edits(kb, [e for _d, e in reach], sig, sites)

    # rank 3: monitors
    out += _monitors(kb, sites, sig, thresholds)

    # rank 2: new rules from the KB's own guards for an action; ranks 4-5: synthesised rules, step swaps
    out += _derived_rules(kb, sites)
    out += _new_rules(kb, sites, sig)
    out += _step_swaps(kb)
    out += ontology.mirror_candidates(kb, sites, {e.key for _d, e in reach})
    # a monitor's own edits (its trigger, its priority) come after the rules' edits of their rank
    out = [replace(c, rank=max(c.rank + 1, 2)) if c.diff["key"].startswith("L5.monitor.") and c.kind in MONITOR_EDITS else c for c in out]
    out.sort(key=lambda c: c.rank)  # stable: evidence order within a rank
    seen: set[str] = set()
    unique = []
    for c in out:  # the same edit from two sites: keep its first (lowest-rank) occurrence
        d = c.digest()
        if d not in seen:
            seen.add(d)
            unique.append(c)
    return unique


def _loose(text: str) -> str:
    return "".join(ch for ch in text if not ch.isspace())


def _done_relations(kb: ir.KB, task_keys: list[str]) -> list[ir.Relation]:
    """The derived relations the ``done`` conditions of these L7 tasks name, in task and literal order."""
    out: list[ir.Relation] = []
    for k in task_keys:
        t = kb.get(k)
        for l in t.done if isinstance(t, ir.Task) else ():
            if isinstance(l, ir.AtomLit):
                out += [e for e in kb.entries if isinstance(e, ir.Relation) and e.name == l.atom.pred and e not in out]
    return out


def _pred_cmp_inversions(e: ir.Relation, rank: int = 0) -> list[Candidate]:
    out = []
    for ci, c in enumerate(e.clauses):
        for i in _cmp_lits(c.body):
            l = c.body[i]
            for op in _flips(l.op):
                body = c.body[:i] + (ir.Cmp(op, l.left, l.right),) + c.body[i + 1 :]
                out.append(Candidate(rank, "cmp_invert", _diff("modify_predicate", e.key, "clauses", _rewrite(e, ci, replace(c, body=body)), f"invert {l.dsl()} in {e.name} ({op})")))
    return out


def _var_counts(lits, head=None) -> dict[str, int]:
    counts: dict[str, int] = {}
    atoms = [l.atom for l in lits if isinstance(l, ir.AtomLit)] + ([head] if head is not None else [])
    for a in atoms:
        for t in a.args:
            if isinstance(t, ir.Var) and t.name != "_":
                counts[t.name] = counts.get(t.name, 0) + 1
    return counts


def threshold_order(t: ir.Threshold, direction: int = 0) -> list[int]:
    """Values to try for a threshold, large moves first: half and then a quarter of the way to
    each bound (upwards first, or in ``direction`` first; after a rejected half-way move the
    editor tries the quarter, a bisection), then the pattern search's first steps (+-1, +-2),
    the bounds, then the rest of the pattern. A threshold's effect is often a plateau (a
    monitor's patience, a controller's gain) that +-1 steps do not leave within a round budget."""
    up = [t.value + -(-(t.hi - t.value) // 2), t.value + -(-(t.hi - t.value) // 4)]
    down = [t.value - -(-(t.value - t.lo) // 2), t.value - -(-(t.value - t.lo) // 4)]
    pat = pattern_values(t)
    if direction < 0:
        first = down + up
        pat = sorted(pat[:4], key=lambda v: v > t.value) + pat[4:]
    else:
        first = up + down
        if direction > 0:
            pat = sorted(pat[:4], key=lambda v: v < t.value) + pat[4:]
    out: list[int] = []
    for v in first + pat[:4] + [t.hi, t.lo] + pat[4:]:
        if t.lo <= v <= t.hi and v != t.value and v not in out:
            out.append(v)
    return out


def _threshold_moves(t: ir.Threshold, rank: int, direction: int = 0) -> list[Candidate]:
    return [
        Candidate(rank, "threshold", _diff("modify_threshold", t.key, "value", {"value": v}, f"pattern search on {t.name}: {t.value} -> {v}"))
        for v in threshold_order(t, direction)
    ]


def _interleaved_moves(ts: list[ir.Threshold], rank: int, directions: dict[str, int]) -> list[Candidate]:
    """Moves of several thresholds, round-robin: each one's first value before any one's second
    (the per-kind screening limit then reaches every threshold, not only the first two)."""
    return round_robin([_threshold_moves(t, rank, directions.get(t.key, 0)) for t in ts])


_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_USERS = (ir.Rule, ir.Monitor, ir.Recovery, ir.Task, ir.Threshold)


def reachable(kb: ir.KB, keys: list[str]) -> list[tuple[int, object]]:
    """(depth, entry) for the entries ``keys`` (depth 0) and, transitively, the predicates,
    targets, fields, operators and skills their text names, breadth first."""
    defs: dict[str, list] = {}
    for e in kb.entries:
        if not isinstance(e, _USERS):
            defs.setdefault(e.name, []).append(e)
    seen: set[str] = set()
    out: list[tuple[int, object]] = []
    frontier = [kb.get(k) for k in keys if kb.get(k) is not None]
    depth = 0
    while frontier:
        nxt = []
        for e in frontier:
            if e.key in seen:
                continue
            seen.add(e.key)
            out.append((depth, e))
            for tok in sorted(set(_IDENT.findall(e.dsl()))):
                nxt += [d for d in defs.get(tok, ()) if d.key not in seen]
        frontier = nxt
        depth += 1
    return out


def reachable_thresholds(kb: ir.KB, keys, reach: list[tuple[int, object]] | None = None) -> list[str]:
    """Thresholds read by the entries ``keys`` or, transitively, by the predicates, targets,
    fields, operators and skills they name; nearest first, then KB order. ``reach``: what
    :func:`reachable` already gave for ``keys``."""
    thresholds = [e.name for e in kb.by_kind("threshold")]
    found: list[str] = []
    for _d, e in reach if reach is not None else reachable(kb, list(keys)):
        tokens = set(_IDENT.findall(e.dsl()))
        found += [n for n in thresholds if n in tokens and n not in found]
    return found


def _priority_moves(kb: ir.KB, s: Site) -> list[Candidate]:
    d = s.decision
    w = _editable(kb, d.rule_key)
    out = []
    for key, _action, prio in d.fired:
        if key == d.rule_key:
            continue
        a = _editable(kb, key)
        if a is None:
            continue
        pw = w.priority if w is not None else d.priority
        if pw is None:
            continue
        out.append(Candidate(1, "priority", _diff("modify_priority", a.key, "priority", {"priority": pw + 1}, f"{a.name} above {d.rule_key}")))
        if w is not None:
            out.append(Candidate(1, "priority", _diff("modify_priority", w.key, "priority", {"priority": a.priority - 1}, f"{w.name} below {a.name}")))
            out.append(Candidate(1, "priority", _diff("modify_priority", a.key, "priority", {"priority": w.priority}, f"{a.name} takes {w.name}'s priority")))
            out.append(Candidate(1, "priority", _diff("modify_priority", w.key, "priority", {"priority": a.priority}, f"{w.name} takes {a.name}'s priority")))
    return out


def _literal_adds(kb: ir.KB, r, sig: dict) -> list[Candidate]:
    vt = var_types(r.guard, sig, _action_types(kb, r.action))
    present = {l.atom for l in r.guard if isinstance(l, ir.AtomLit)}
    out = []
    for pred, types in sig.items():
        if pred == "did" or pred.startswith("k_"):
            continue
        for args in _fillings(types, vt, allow_free=True):
            atom = ir.Atom(pred, args)
            if atom in present:
                continue
            for neg in (False, True):
                lit = ir.AtomLit(atom, negated=neg)
                out.append(Candidate(1, "guard_add", _diff("modify_rule_guard", r.key, "guard", _guard_text(r.guard + (lit,)), f"add {lit.dsl()} to {r.name}"), note=lit))
    # first the positive literals that bind an action variable the guard leaves unbound, then
    # those over a variable the rule mentions once, then the rest (stable)
    bound = {a.name for l in r.guard if isinstance(l, ir.AtomLit) and not l.negated for a in l.atom.args if isinstance(a, ir.Var)}
    free = {a.name for a in r.action.args if isinstance(a, ir.Var) and a.name != "_"} - bound
    counts = _var_counts(r.guard, ir.Atom(r.action.name, tuple(r.action.args)))
    def key(c: Candidate) -> int:
        lit = c.note
        names = {a.name for a in lit.atom.args if isinstance(a, ir.Var)}
        if not lit.negated and names & free:
            return 0
        if names & {v for v, n in counts.items() if n == 1}:
            return 1
        return 2
    out.sort(key=key)
    return out


def _action_types(kb: ir.KB, action: ir.Action) -> dict[str, str]:
    op = kb.get(f"L3.operator.{action.name}")
    out: dict[str, str] = {}
    if isinstance(op, ir.Operator):
        for p, a in zip(op.params, action.args):
            if isinstance(a, ir.Var) and a.name != "_":
                out[a.name] = p.type
    return out


def _int_preds(sig: dict) -> list[tuple[str, int]]:
    return [(p, len(t)) for p, t in sig.items() if t and t[-1] == "int" and len(t) <= 2 and not p.startswith("k_")]


def _monitors(kb: ir.KB, sites: list[Site], sig: dict, thresholds: dict) -> list[Candidate]:
    out = []
    text_wo = {n: sum(n in e.dsl() for e in kb.entries if not isinstance(e, ir.Threshold)) for n in thresholds}
    order = sorted(thresholds, key=lambda n: (text_wo[n] > 0, list(thresholds).index(n)))
    rules = [r for r in kb.by_kind("rule") if isinstance(r, ir.Rule)]
    winners = {s.decision.rule_key for s in sites}
    prio = _slot(kb, sites)
    existing = {m.name for m in kb.by_kind("monitor")}
    for n in order:
        unused = text_wo[n] == 0
        for p, ar in _int_preds(sig):
            head = f"{p}(N)" if ar == 1 else f"{p}(_, N)"
            for r in sorted(rules, key=lambda r: (r.key in winners, -r.priority)):
                name = f"auto_{p}_{n}_{r.name.lower()}"
                if name in existing:
                    continue
                payload = f"monitor {name} priority {prio} when {head}, N >= {n} recover {r.name}."
                out.append(Candidate(3 if unused else 5, "monitor", _diff("add_monitor", f"L5.monitor.{name}", "", payload, f"no-progress monitor on {p} >= {n}")))
    for s in sites:
        if s.point.reason != "invalid":
            continue
        for c in _new_rules(kb, [s], sig, as_monitor=True):
            out.append(c)
    return out


def _slot(kb: ir.KB, sites: list[Site]) -> int:
    """A priority just above the rule that fired at the first site with a winner."""
    for s in sites:
        if s.decision.status == "action" and s.decision.priority is not None:
            return s.decision.priority + 1
    prios = [r.priority for r in kb.by_kind("rule")]
    return max(0, min(prios) - 1) if prios else 10


def _slots(kb: ir.KB, sites: list[Site]) -> list[int]:
    """Priorities for a new rule: just above the winners of the first two sites that differ,
    then a fallback just below every L4 rule."""
    slots: list[int] = []
    for s in sites:
        p = _slot(kb, [s])
        if p not in slots and len(slots) < 2:
            slots.append(p)
    prios = [r.priority for r in kb.by_kind("rule") if isinstance(r, ir.Rule)]
    bottom = max(0, min(prios) - 1) if prios else 10
    if bottom not in slots:
        slots.append(bottom)
    return slots


def _covering(types: tuple[str, ...], params: list[ir.Param]):
    """Argument tuples of a predicate that bind every operator parameter exactly once."""
    options = []
    for t in types:
        options.append([ir.Var(p.var) for p in params if _compatible(t, p.type)] + [ir.Var("_")])
    for args in product(*options):
        named = [a.name for a in args if a.name != "_"]
        if sorted(named) == sorted(p.var for p in params) and len(named) == len(set(named)):
            yield tuple(args)


def _new_rules(kb: ir.KB, sites: list[Site], sig: dict, as_monitor: bool = False) -> list[Candidate]:
    out: list[Candidate] = []
    preds = [(p, t) for p, t in sig.items() if p != "did" and not p.startswith("k_")]
    ops = [o for o in kb.by_kind("operator") if isinstance(o, ir.Operator)]
    # operators a monitor or recovery rule fell back on at a site: a rule doing that up front ranks 2
    recovered: dict[str, int] = {}
    for s in sites:
        if s.decision.action and str(s.decision.rule_key or "").startswith("L5."):
            op = s.decision.action.split("(")[0]
            recovered[op] = recovered.get(op, 0) + 1
    ops.sort(key=lambda o: -recovered.get(o.name, 0))  # the most frequent fallback first
    seen_payloads: set[str] = set()
    if as_monitor:
        chosen = [(s, _slot(kb, [s])) for s in sites]
    else:  # new rules: slotted above the winners of the first two sites that differ, and below every rule
        chosen = [(sites[0] if sites else None, p) for p in _slots(kb, sites)]
    for s, prio in chosen:
        if s is None:
            continue
        for o in ops:
            action = ir.Action(o.name, tuple(ir.Var(p.var) for p in o.params))
            singles = [ir.AtomLit(ir.Atom(p, args)) for p, t in preds for args in _covering(t, list(o.params))] if o.params else [ir.AtomLit(ir.Atom(p, ())) for p, t in preds if not t]
            guards: list[tuple] = [(l,) for l in singles]
            if as_monitor:  # the site's 0-ary observations (e.g. "nothing happens") first: a monitor on what went wrong there
                zero = sorted({f[0] for f in s.point.facts if len(f) == 1 and sig.get(f[0]) == ()})
                guards = [(ir.AtomLit(ir.Atom(z, ())),) + g for z in zero for g in guards] + guards
            else:
                vt = {p.var: p.type for p in o.params}
                for l in singles[:6]:
                    for p, t in preds:
                        for args in _fillings(t, vt, max_vars=1):
                            if p == l.atom.pred:
                                continue
                            for neg in (True, False):
                                guards.append((l, ir.AtomLit(ir.Atom(p, args), negated=neg)))
            for g in guards:
                body = ir.body_dsl(g)
                tag = hashlib.sha256(f"{o.name}|{body}".encode()).hexdigest()[:6]
                if as_monitor:
                    name = f"auto_{o.name}_{tag}"
                    payload = f"monitor {name} priority {prio} when {body} recover do {action.dsl()}."
                    c = Candidate(3, "monitor", _diff("add_monitor", f"L5.monitor.{name}", "", payload, f"on {body} do {action.dsl()}"))
                else:
                    name = f"Syn{_camel(o.name)}{tag}"
                    payload = f"rule {name} priority {prio} when {body} do {action.dsl()}."
                    c = Candidate((2 if o.name in recovered else 4) if len(g) == 1 else 5, "rule", _diff("add_rule", f"L4.rule.{name}", "", payload, f"new rule {body} -> {action.dsl()}"))
                if payload not in seen_payloads:
                    seen_payloads.add(payload)
                    out.append(c)
    out.sort(key=lambda c: c.rank)  # one-literal guards of every operator before any two-literal one
    return out[:MAX_RULES]


def _binds(lits, action: ir.Action) -> bool:
    bound = {a.name for l in lits if isinstance(l, ir.AtomLit) and not l.negated for a in l.atom.args if isinstance(a, ir.Var)}
    return all(a.name in bound for a in action.args if isinstance(a, ir.Var) and a.name != "_")


def _derived_rules(kb: ir.KB, sites: list[Site]) -> list[Candidate]:
    """New L4 rules whose guard the KB already states for that action: an operator's
    precondition; a monitor's trigger (the recovery done up front); the guard of a rule,
    recovery or monitor with that action minus one literal (a more general sibling)."""
    sources: list[tuple[str, tuple, ir.Action]] = []
    for o in kb.by_kind("operator"):
        if isinstance(o, ir.Operator) and o.pre:
            sources.append((f"{o.name}'s precondition", tuple(o.pre), ir.Action(o.name, tuple(ir.Var(p.var) for p in o.params))))
    for e in kb.entries:
        if isinstance(e, ir.Monitor) and e.recover_action is not None:
            sources.append((f"{e.name}'s trigger", tuple(e.trigger), e.recover_action))
    for e in kb.entries:
        lits, action = None, None
        if isinstance(e, (ir.Rule, ir.Recovery)):
            lits, action = tuple(e.guard), e.action
        elif isinstance(e, ir.Monitor) and e.recover_action is not None:
            lits, action = tuple(e.trigger), e.recover_action
        if lits and len(lits) >= 2:
            for j in range(len(lits)):
                sources.append((f"{e.name} without {lits[j].dsl()}", lits[:j] + lits[j + 1 :], action))
    slots = _slots(kb, sites)
    out: list[Candidate] = []
    seen: set[str] = set()
    for prio in slots:
        for why, lits, action in sources:
            if not lits or not _binds(lits, action):
                continue
            body = ir.body_dsl(lits)
            tag = hashlib.sha256(f"{action.dsl()}|{body}".encode()).hexdigest()[:6]
            name = f"Syn{_camel(action.name)}{tag}"
            payload = f"rule {name} priority {prio} when {body} do {action.dsl()}."
            if payload in seen:
                continue
            seen.add(payload)
            out.append(Candidate(2, "rule", _diff("add_rule", f"L4.rule.{name}", "", payload, f"new rule from {why}: {body} -> {action.dsl()}")))
    return out


def _step_swaps(kb: ir.KB) -> list[Candidate]:
    out = []
    for t in kb.by_kind("task"):
        if not isinstance(t, ir.Task):
            continue
        for i in range(len(t.steps) - 1):
            steps = t.steps[:i] + (t.steps[i + 1], t.steps[i]) + t.steps[i + 2 :]
            payload = "\n".join(s.dsl().strip() for s in steps)
            out.append(Candidate(5, "steps", _diff("update_decomposition", t.key, "steps", payload, f"swap steps {t.steps[i].name} and {t.steps[i + 1].name} of {t.name}")))
    return out
