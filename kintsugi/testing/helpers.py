"""Assertions for KB tests: ``assert_decides``, ``assert_never`` and the gate's three propositions."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Iterable

from .. import ir
from ..engine import Decision, Engine, State

_ENGINES: dict[Any, tuple[Any, Engine]] = {}


def engine_of(kb: Any) -> Engine:
    """An :class:`Engine` for a KB path, ``ir.KB``, ``Checked``, ``GeneratedKB`` or ``Engine`` (cached)."""
    if isinstance(kb, Engine):
        return kb
    if isinstance(kb, (str, Path)):
        p = Path(kb).resolve()
        key: Any = (str(p), p.stat().st_mtime_ns if p.exists() else 0)
    else:
        key = id(kb)
    hit = _ENGINES.get(key)
    if hit is not None and (isinstance(kb, (str, Path)) or hit[0] is kb):
        return hit[1]
    from .kbinfo import checked_of

    eng = Engine(checked_of(kb))
    if len(_ENGINES) > 64:
        _ENGINES.clear()
    _ENGINES[key] = (kb, eng)
    return eng


def _state(state: Any) -> State:
    if isinstance(state, State):
        return state
    if isinstance(state, (str, Path)):
        from ..engine import load_state

        return load_state(state)
    if isinstance(state, dict):
        return State.of([tuple(f) for f in state.get("facts", [])], [tuple(f) for f in state.get("prev", [])])
    return State.of(state)


def describe(state: State, decision: Decision | None = None) -> str:
    """A state (and the decision on it) as text a person can paste into ``kintsugi solve --state``."""
    text = "state: " + json.dumps(state.to_json(), sort_keys=True)
    if decision is not None:
        text += "\n" + decision.render()
    return text


def assert_decides(kb: Any, state: Any, action: str | None, *, rule: str | None = None, status: str | None = None) -> Decision:
    """The KB's decision on ``state`` is ``action`` (clingo's text, e.g. ``"put(mug_1,table_1)"``;
    None for no action), chosen by ``rule`` (a rule name or entry key) when given. Returns the decision."""
    eng = engine_of(kb)
    st = _state(state)
    d = eng.decide(st, why_not=True)
    problems = []
    if status is not None and d.status != status:
        problems.append(f"status {d.status!r}, expected {status!r}")
    if action is None and status is None and d.status == "action":
        problems.append(f"action {d.action!r}, expected no action")
    if action is not None and d.action != action.replace(" ", ""):
        problems.append(f"action {d.action!r}, expected {action.replace(' ', '')!r}")
    if rule is not None and d.rule_key != rule and d.rule != rule:
        problems.append(f"rule {d.rule_key!r}, expected {rule!r}")
    if problems:
        raise AssertionError("; ".join(problems) + "\n" + describe(st, d))
    return d


def assert_never(
    kb: Any,
    states: Any,
    predicate: Callable[[State, Decision], bool],
    *,
    max_examples: int = 200,
    derandomize: bool = True,
    why_not: bool = False,
) -> None:
    """``predicate(state, decision)`` is false for every state.

    ``states`` is a hypothesis strategy (e.g. :func:`kintsugi.testing.states`) or an iterable
    of states. With a strategy, hypothesis searches ``max_examples`` states (a fixed sequence
    unless ``derandomize=False``) and shrinks a counterexample to a minimal state, reported with
    the decision and its proof."""
    eng = engine_of(kb)
    name = getattr(predicate, "__name__", "predicate")

    def one(st: State) -> None:
        d = eng.decide(st, why_not=why_not)
        if predicate(st, d):
            raise AssertionError(f"{name} holds for this state:\n{describe(st, d)}")

    from hypothesis.strategies import SearchStrategy

    if not isinstance(states, SearchStrategy):
        for s in states:
            one(_state(s))
        return
    from hypothesis import HealthCheck, Phase, given, seed, settings

    # no explain phase: it re-runs the failing example under a line tracer, which makes a
    # Python-evaluated decision orders of magnitude slower. A fixed seed rather than
    # hypothesis's derandomize, whose seed is a digest of this function's source text
    # (settings included): the examples drawn must not change when this code is edited.
    @settings(max_examples=max_examples, deadline=None, derandomize=False, database=None,
              phases=(Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink),
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
    @given(states)
    def search(state: State) -> None:
        one(state)

    if derandomize:
        search = seed(0)(search)
    search.__name__ = f"assert_never[{name}]"
    search()


# ------------------------------------------------------------------ the gate's propositions


def check_type_preservation(kb: ir.KB, diff) -> ir.KB | None:
    """(1) a diff the applier accepts yields a KB that passes the checker and loads into clingo.
    Returns the new KB, or None when the applier refused the diff (with a DiffError)."""
    from ..checker import check
    from ..edits import apply
    from ..errors import DiffError

    try:
        new, _audit = apply(kb, diff)
    except DiffError as e:
        assert str(e), "a refusal names its problem"
        return None
    checked = check(new)
    Engine(checked)
    return new


def decisions_on(kb_path: str | Path, states: Iterable[Any]) -> list[str]:
    """The decisions (with proofs and why-not) of the KB file on each state, as canonical JSON."""
    from ..gate import load_kb

    eng = Engine(load_kb(kb_path))
    return [json.dumps(eng.decide(_state(s), why_not=True).to_dict(), sort_keys=True) for s in states]


def check_gate(kb_path: str | Path, diff, verifier, ledger, *, states: Iterable[Any] = (), name: str | None = None):
    """Gate one diff and check the verifier's propositions on the outcome:

    (2) an accepted edit has the protected bank non-decreasing and the focused bank improving
    (or equal, with the declared health metric improving), and is the deployed version;
    (3) after a refused or rejected diff the KB file and its decisions on ``states`` are
    byte-identical to before. The ledger stays consistent either way. Returns the gate result."""
    from ..edits import kb_sha
    from ..gate import gate, load_kb

    path = Path(kb_path)
    states = list(states)
    before_bytes = path.read_bytes()
    before = decisions_on(path, states)
    name = name or path.stem
    result = gate(path, diff, verifier, ledger, name=name)
    assert ledger.integrity_problems() == [], ledger.integrity_problems()
    if result.decision == "kept":
        v = result.verdict
        assert v.protect_after.solved >= v.protect_before.solved, "accepted an edit that regressed the protected bank"
        assert v.focus_after.solved > v.focus_before.solved or (
            v.focus_after.solved == v.focus_before.solved and v.focus_after.health is not None
            and v.focus_before.health is not None and v.focus_after.health > v.focus_before.health
        ), "accepted an edit that improved neither the focused bank nor its health"
        assert ledger.head(name) == kb_sha(load_kb(path)), "the accepted version is not the deployed one"
    else:
        assert path.read_bytes() == before_bytes, f"a {result.decision} diff changed the deployed KB file"
        assert decisions_on(path, states) == before, f"a {result.decision} diff changed the deployed decisions"
        assert result.message or result.verdict, "a refusal carries its reason"
    return result
