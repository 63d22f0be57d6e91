"""Property test: the clingo engine and the plain-Python reference interpreter agree.

Random small KBs come from ``kintsugi.testing.kbs()`` (typed raw facts, a field, recursive
and stratified predicates with negation, comparisons, arithmetic and aggregates,
operators with preconditions, rules with tied priorities, monitors, recovery rules
and task schemas), parsed and checked; states over a small universe come from
``kintsugi.testing.states(kb)`` (drawn by hypothesis, so they shrink too) and are
decided by both. The winner, its rule key, the whole fired list and the status must
agree, every atom of the engine's proof must be true in the reference's model, and
the trace must stay inside the KB.

``KINTSUGI_EQUIV_EXAMPLES`` (default 200) sets the number of KBs; set
``KINTSUGI_EQUIV_RANDOM=1`` to draw fresh examples instead of the fixed sequence.
"""

from __future__ import annotations

import os
import re
import time
from collections import Counter

import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

from kintsugi.checker import check
from kintsugi.engine import Engine, State, trace_within_kb
from kintsugi.errors import KBSyntaxError, KBTypeError
from oracle.reference import ReferenceInterpreter, format_value, value_from_state
from kintsugi.syntax import kb_from_text
from kintsugi.testing import kbs, states

EXAMPLES = int(os.environ.get("KINTSUGI_EQUIV_EXAMPLES", "200"))
RANDOM = os.environ.get("KINTSUGI_EQUIV_RANDOM") == "1"
#: skip shrinking (long random hunts: report the first failure as found)
NO_SHRINK = os.environ.get("KINTSUGI_EQUIV_NOSHRINK") == "1"
STATES_PER_KB = 6
MIN_VALID_RATIO = 0.8

STATE_OPTIONS = dict(fields=("f0",), density=(0.15, 0.3, 0.5), prev_density=0.4, did=0.6)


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
    (re.compile(r"(rule|recovery|monitor|task) (\w+) proposes (.*)\Z"), "fires_named"),
]

_KEY_PREFIX = {"rule": "L4.rule.", "recovery": "L5.recovery.", "monitor": "L5.monitor.", "task": "L7.task."}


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
    if kind == "fires_named":
        key = _KEY_PREFIX[m.group(1)] + m.group(2)
        return any(k == key and a == m.group(3) for k, a, _p in fired)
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
        gen = data.draw(kbs(only_valid=False))
        text = gen.text
        stats["generated"] += 1
        try:
            kb = gen.kb()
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
        stats["kb:recursive"] += any(re.search(rf"^  {p}\(.*:-.*\b{p}\(", text, re.M) for p, _ in gen.preds)
        engine = Engine(checked, cache_size=0)
        ref = ReferenceInterpreter(checked)
        drawn = states(gen, **STATE_OPTIONS)
        for _ in range(STATES_PER_KB):
            compare(engine, ref, data.draw(drawn), kb, stats, text)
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
