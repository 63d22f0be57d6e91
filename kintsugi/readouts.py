"""Ablation readouts beyond execution (``kintsugi ablate --readouts``).

Execution success shows only what clean rollouts exercise. Four more readouts ask each
KB variant about states collected once, with the full KB, from the environment:

* **query**: the expected truth of named predicates on the collected states. The
  expectations come from the environment's own state (an env's optional
  ``ground_truth()`` returns ``(pred, args_prefix, truth)`` items; the policy never sees
  them), never from the KB's output. A case passes when the variant derives an atom of
  ``pred`` whose arguments start with ``args_prefix`` exactly when ``truth`` holds.
* **plan**: for every episode's first state, some L7 task schema is active and has a
  current step (the bank's goal is covered by a schema and its decomposition).
* **effect**: every collected transition whose action was an operator with effects. The
  variant decides the state before (with the full KB's action forced), then the state
  after; the case passes when the variant states an effect for that operator and its
  verdict (``failed_effect``) agrees with the environment's own report (``invalid``: the
  command had no effect).
* **stress**: the first episodes again, with an invalid command sent in place of the
  policy's at one step; the case passes when the episode still succeeds.

A readout a domain cannot support is ``None`` (printed ``n/a``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from .domain import Domain, EpisodeSpec, PrimitiveCall
from .engine import Engine, State
from .errors import KintsugiError


@dataclass(frozen=True)
class Transition:
    episode_id: str
    step: int
    state: State
    action: str
    operator: str
    calls: tuple[PrimitiveCall, ...]
    fields: tuple[tuple, ...]
    invalid: bool
    next_facts: tuple[tuple, ...]


@dataclass(frozen=True)
class Truth:
    episode_id: str
    step: int
    state: State
    pred: str
    prefix: tuple
    truth: bool


@dataclass(frozen=True)
class Collected:
    first_states: tuple[tuple[str, State], ...] = ()
    transitions: tuple[Transition, ...] = ()
    truths: tuple[Truth, ...] = ()
    #: episodes the stress probe replays
    stress_specs: tuple[EpisodeSpec, ...] = ()
    stress_call: PrimitiveCall | None = None


@dataclass(frozen=True)
class Readout:
    passed: int
    total: int

    def text(self) -> str:
        return f"{self.passed}/{self.total}"


@dataclass(frozen=True)
class ReadoutRow:
    query: Readout | None = None
    plan: Readout | None = None
    effect: Readout | None = None
    stress: Readout | None = None
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {k: (None if v is None else {"passed": v.passed, "total": v.total}) for k, v in (("query", self.query), ("plan", self.plan), ("effect", self.effect), ("stress", self.stress))}


def collect(domain: Domain, specs: list[EpisodeSpec], engine: Engine, *, stress_episodes: int = 3, max_steps: int | None = None) -> Collected:
    """Roll the full KB out on ``specs`` and keep what the readouts need."""
    first, trans, truths = [], [], []
    for spec in specs:
        env = domain.make_env(spec)
        try:
            obs = env.reset()
            prev: tuple = ()
            horizon = spec.horizon if max_steps is None else min(spec.horizon, max_steps)
            for step in range(horizon):
                state = State.of(obs.facts, prev)
                if step == 0:
                    first.append((spec.episode_id, state))
                truth_of = getattr(env, "ground_truth", None)
                if callable(truth_of):
                    truths += [Truth(spec.episode_id, step, state, p, tuple(a), bool(t)) for p, a, t in truth_of()]
                d = engine.decide(state, trace=False)
                if d.status != "action":
                    break
                result = env.execute(d.calls)
                if d.operator and engine.checked.operators[d.operator].eff:
                    trans.append(Transition(spec.episode_id, step, state, d.action or "", d.operator, d.calls, d.fields, bool(result.invalid), result.observation.facts))
                prev, obs = d.fields, result.observation
                if result.success or result.done:
                    break
        finally:
            env.close()
    call = None
    if "command" in engine.checked.primitives:
        call = PrimitiveCall("command", ("xyzzy the frobnitz",))
    return Collected(tuple(first), tuple(trans), tuple(truths), tuple(specs[:stress_episodes]), call)


def _restrict(engine: Engine, state: State) -> State:
    """The state as a variant sees it: previous-step fields it does not declare are dropped."""
    return State.of(state.facts, tuple(f for f in state.prev if f[0] in engine.field_names))


def query_readout(engine: Engine, col: Collected) -> Readout | None:
    if not col.truths:
        return None
    passed = 0
    models: dict = {}
    for t in col.truths:
        key = (t.episode_id, t.step)
        if key not in models:
            models[key] = _atoms(engine, _restrict(engine, t.state))
        atoms = models[key]
        sig = engine.checked.signatures.get(t.pred)
        if sig is None:
            continue  # the variant lost the predicate: the case fails
        got = any(a[: len(t.prefix)] == t.prefix for a in atoms.get(t.pred, ()))
        passed += int(got == t.truth)
    return Readout(passed, len(col.truths))


def _model(engine: Engine, state: State):
    """The state's model: the fast path when it covers the program, else a fresh solve."""
    from .fastpath import Unsupported

    if engine.fast is not None:
        try:
            return engine.fast.model(state)
        except Unsupported:
            pass
    return engine.solve(state)


def _atoms(engine: Engine, state: State) -> dict[str, list[tuple]]:
    from .engine import symbol_to_fact

    model = _model(engine, state)
    out: dict[str, list[tuple]] = {}
    for name, sig in engine.checked.signatures.items():
        out[name] = [symbol_to_fact(s)[1:] for s in model.lookup(name, len(sig.types))]
    return out


def plan_readout(engine: Engine, col: Collected) -> Readout | None:
    if not col.first_states:
        return None
    passed = 0
    for _eid, state in col.first_states:
        model = _model(engine, _restrict(engine, state))
        active = {str(s.arguments[0]) for s in model.lookup("k_task", 2)}
        current = {str(s.arguments[0]) for s in model.lookup("k_cur", 3)}
        passed += int(bool(active & current))
    return Readout(passed, len(col.first_states))


def effect_readout(engine: Engine, col: Collected) -> Readout | None:
    if not col.transitions:
        return None
    passed = 0
    for t in col.transitions:
        op = engine.checked.operators.get(t.operator)
        if op is None or not op.eff:
            continue  # no expectation: the case fails
        try:
            before = engine.decide(_restrict(engine, t.state), trace=False)
        except KintsugiError:
            continue
        fields = tuple(f for f in before.fields if f[0] != "did") + tuple(f for f in t.fields if f[0] == "did")
        after = engine.decide(State.of(t.next_facts, tuple(sorted(fields, key=str))), trace=False)
        failed = any(f.split(":", 1)[0].split("(", 1)[0] == t.operator for f in after.failed_effects)
        passed += int(failed == t.invalid)
    return Readout(passed, len(col.transitions))


class _InjectingEnv:
    def __init__(self, env, call: PrimitiveCall, at: int):
        self.env, self.call, self.at, self.n = env, call, at, 0

    def reset(self):
        return self.env.reset()

    def execute(self, calls):
        self.n += 1
        return self.env.execute((self.call,) if self.n == self.at else calls)

    def close(self):
        self.env.close()


class _InjectingDomain(Domain):
    def __init__(self, inner: Domain, call: PrimitiveCall, at: int):
        self.inner, self.call, self.at = inner, call, at
        self.name = inner.name

    def banks(self):
        return self.inner.banks()

    def episodes(self, bank, **options):
        return self.inner.episodes(bank, **options)

    def make_env(self, spec):
        return _InjectingEnv(self.inner.make_env(spec), self.call, self.at)

    def default_kb(self):
        return self.inner.default_kb()


def stress_readout(engine: Engine, domain: Domain, col: Collected, *, at: int = 2) -> Readout | None:
    """Send ``col.stress_call`` in place of the policy's ``at``-th command; recovery = success."""
    from .runner import run_episode

    if col.stress_call is None or not col.stress_specs:
        return None
    wrapped = _InjectingDomain(domain, col.stress_call, at)
    passed = 0
    for spec in col.stress_specs:
        rec = run_episode(engine, wrapped, spec, keep_log=False)
        passed += int(rec.success)
    return Readout(passed, len(col.stress_specs))


def readouts(engine: Engine, domain: Domain, col: Collected) -> ReadoutRow:
    return ReadoutRow(query_readout(engine, col), plan_readout(engine, col), effect_readout(engine, col), stress_readout(engine, domain, col))


def with_extra(row: ReadoutRow, **extra) -> ReadoutRow:
    return replace(row, extra={**row.extra, **extra})
