"""One episode: roll a KB policy out in a domain, step by step, and record what happened.

The loop is the same everywhere: the adapter's S0 raw facts plus the previous step's L0
fields form the state, the engine decides, the ground skill binding goes to the
environment. Success is the environment's own signal. No LLM is called.

Banks of episodes (a process pool or Ray) are :mod:`kintsugi.backends` and
:mod:`kintsugi.runner`; both hand each episode to :func:`run_episode`.
"""

from __future__ import annotations

import gc
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .budgets import DEFAULT_BUDGETS, Budgets, call_guarded, statm_bytes
from .domain import Domain, EpisodeSpec
from .engine import Engine, State
from .errors import BudgetError, KintsugiError


@dataclass
class EpisodeRecord:
    episode_id: str
    family: str
    success: bool
    steps: int
    invalid_actions: int = 0
    recovery_firings: int = 0
    no_action: bool = False
    #: L3: steps whose operator effects did not hold in the next state (expectation failures)
    effect_failures: int = 0
    wall_s: float = 0.0
    engine_s: float = 0.0
    env_s: float = 0.0
    error: str | None = None
    #: why the episode errored: budget (a budget ran out), kb (engine/KB error), simulator
    #: (an exception inside the environment), crashed (its worker died, even when retried)
    error_kind: str | None = None
    #: per-step records (rule, action, feedback, trace) kept for failed episodes
    steps_log: list[dict] = field(default_factory=list)

    @property
    def kept_states(self) -> bool:
        """Its step log holds the state of every step (``run_episode(keep_states=True)``)."""
        return bool(self.steps_log) and all("state" in s for s in self.steps_log)

    def summary_dict(self) -> dict:
        d = asdict(self)
        d.pop("steps_log")
        return d


#: the heap is frozen (:func:`gc.freeze`) at the start of every episode, so the collector's
#: full passes scan only what the current episode allocated, not the simulator's and the
#: engine's long-lived objects (those passes were about 4% of a MetaWorld KB episode). When
#: the process's resident memory has grown by this factor since the last refresh, the heap
#: is unfrozen and collected in full first: cyclic garbage frozen meanwhile is freed then,
#: so memory stays within this factor of the last refresh. 0 leaves the collector alone.
GC_REFRESH_GROWTH = 1.5
_resident_at_refresh = [0]
#: the parent's resident memory when it last forked. A forked worker's own resident memory
#: starts far below it and rises as the worker first touches the pages it shares with its
#: parent (its KB, its imports): that is not growth, so a worker measures growth from the
#: larger of the two (else its first refresh is a full collection of everything it
#: inherited, about 0.1-0.2 s, triggered by no garbage at all)
_resident_at_fork = [0]


def _before_fork() -> None:
    if GC_REFRESH_GROWTH > 0:
        try:
            _resident_at_fork[0] = statm_bytes(1)
        except (OSError, ValueError, IndexError):
            _resident_at_fork[0] = 0


def _after_fork_in_child() -> None:
    _resident_at_refresh[0] = max(_resident_at_refresh[0], _resident_at_fork[0])


if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=_before_fork, after_in_child=_after_fork_in_child)


def _resident() -> int:
    """Resident memory (bytes; pages of /proc/self/statm, else the peak from getrusage)."""
    try:
        return statm_bytes(1)
    except (OSError, ValueError, IndexError):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def settle_heap() -> None:
    """Before an episode: freeze the heap, after a full collection when memory grew (above)."""
    if GC_REFRESH_GROWTH <= 0 or not gc.isenabled():
        return
    now = _resident()
    base = _resident_at_refresh[0]
    if base == 0:
        _resident_at_refresh[0] = now
    elif now > base * GC_REFRESH_GROWTH:
        gc.unfreeze()
        gc.collect()
        _resident_at_refresh[0] = _resident()
    gc.freeze()


def run_episode(
    engine: Engine,
    domain: Domain,
    spec: EpisodeSpec,
    *,
    keep_log: bool = True,
    save_states: str | None = None,
    save_traces: str = "failed",
    budgets: Budgets | None = DEFAULT_BUDGETS,
    keep_states: bool = False,
) -> EpisodeRecord:
    """Roll one episode out. Decisions are taken without proofs (the choice is the same);
    when the episode fails (or always, with ``save_traces="all"``) and ``keep_log`` is set,
    every step is decided again with its proof trace (and why-not on the last state).
    ``keep_states``: a successful episode that gets no such log keeps a light one instead
    (each step's state, status, rule and action; no proof, nothing decided again)."""
    t0 = time.perf_counter()  # the record's wall time includes the heap's housekeeping
    settle_heap()
    # the episode wall budget does not: a full collection of a large inherited heap (a
    # worker forked from a big process) can take a second before the episode starts
    t_budget = time.perf_counter()
    engine_s = env_s = 0.0
    steps: list[tuple[State, dict]] = []
    #: the observation each step decided from: its text is read only for the steps of a
    #: reported episode (an adapter may render it when first read)
    seen: list = []
    rec = EpisodeRecord(spec.episode_id, spec.family, False, 0)
    env = None
    try:
        t = time.perf_counter()
        env = domain.make_env(spec)
        obs = env.reset()
        env_s += time.perf_counter() - t
        prev: tuple = ()
        for step in range(spec.horizon):
            if budgets is not None and budgets.episode_s is not None and time.perf_counter() - t_budget > budgets.episode_s:
                raise BudgetError(
                    f"episode wall budget exceeded: {time.perf_counter() - t_budget:.1f} s after {step} steps (--episode-budget {budgets.episode_s:g})",
                    budget="episode_wall",
                )
            t = time.perf_counter()
            state = State.of(obs.facts, prev)
            decision = call_guarded(engine, budgets, lambda: engine.decide(state, validate=step == 0, trace=False))
            engine_s += time.perf_counter() - t
            entry: dict[str, Any] = {"step": step, "status": decision.status}
            if save_states:
                folder = Path(save_states) / spec.episode_id.replace("/", "_")
                folder.mkdir(parents=True, exist_ok=True)
                saved = {**state.to_json(), "decision": {"status": decision.status, "action": decision.action, "rule_key": decision.rule_key, "calls": [c.render() for c in decision.calls]}}
                (folder / f"step_{step:03d}.json").write_text(json.dumps(saved, indent=1) + "\n", encoding="utf-8")
            if decision.failed_effects and steps:  # the previous step's expectation failed
                steps[-1][1]["effect_failed"] = list(decision.failed_effects)
                rec.effect_failures += 1
            steps.append((state, entry))
            seen.append(obs)
            if decision.status != "action":
                rec.no_action = decision.status == "none"
                break
            if decision.rule_key and decision.rule_key.startswith("L5."):
                rec.recovery_firings += 1
            t = time.perf_counter()
            result = env.execute(decision.calls)
            env_s += time.perf_counter() - t
            rec.steps += 1
            rec.invalid_actions += int(result.invalid)
            # the calls are rendered only for a reported episode (_with_observations)
            entry.update(rule=decision.rule_key, action=decision.action, calls=decision.calls, feedback=result.feedback, invalid=bool(result.invalid))
            prev = decision.fields
            obs = result.observation
            if result.success:
                rec.success = True
                break
            if result.done:
                break
    except BudgetError as e:
        rec.error, rec.error_kind = f"{type(e).__name__}: {e}", "budget"
        engine = type(engine)(engine.checked)  # the cut-short decision may have left half-built caches
    except KintsugiError as e:
        rec.error, rec.error_kind = f"{type(e).__name__}: {e}", "kb"
    except Exception as e:  # a simulator fault fails this episode, never the run
        rec.error, rec.error_kind = _simulator_error(e), "simulator"
    finally:
        if env is not None:
            try:
                env.close()
            except Exception as e:
                if rec.error is None:
                    rec.error, rec.error_kind = _simulator_error(e, "while closing the environment"), "simulator"
    rec.engine_s = engine_s
    rec.env_s = env_s
    if keep_log and (not rec.success or save_traces == "all"):
        rec.steps_log = _explain_steps(engine, _with_observations(steps, seen), budgets)
    elif keep_states and rec.success:
        rec.steps_log = [{"step": e["step"], "status": e["status"], "rule": e.get("rule"), "action": e.get("action"), "state": st.to_json(), "light": True} for st, e in steps]
    rec.wall_s = time.perf_counter() - t0
    return rec


def _with_observations(steps: list[tuple[State, dict]], seen: list) -> list[tuple[State, dict]]:
    """Each step's entry with the text of the observation it decided from (reports, `kintsugi
    trace`), right after its status, when the observation has a text; its skill calls rendered."""
    out = []
    for (state, entry), obs in zip(steps, seen):
        if "calls" in entry:
            entry["calls"] = [c.render() for c in entry["calls"]]
        text = obs.text
        if text:
            head = {"step": entry["step"], "status": entry["status"], "observation": text}
            entry = {**head, **entry}
        out.append((state, entry))
    return out


def _simulator_error(e: BaseException, where: str = "") -> str:
    import traceback

    frames = traceback.extract_tb(e.__traceback__)
    at = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno}{', ' + where if where else ''})" if frames else (f" ({where})" if where else "")
    return f"{type(e).__name__}: {e}{at}"


def _explain_steps(engine: Engine, steps: list[tuple[State, dict]], budgets: Budgets | None = DEFAULT_BUDGETS) -> list[dict]:
    """Proof traces for every step, and why-not information for the last one."""
    out = []
    for i, (state, entry) in enumerate(steps):
        entry = dict(entry)
        try:
            d = call_guarded(engine, budgets, lambda: engine.decide(state, why_not=i == len(steps) - 1))
            entry["trace"] = d.trace.to_dict() if d.trace else None
            if d.why_not:
                entry["why_not"] = [w.to_dict() for w in d.why_not]
            entry["state"] = state.to_json()
        except KintsugiError as e:
            entry["error"] = str(e)
        except Exception as e:  # an explanation that fails (e.g. an integer beyond clingo's 32 bits in a proof) is recorded, never fatal
            entry["error"] = _simulator_error(e, "explanation")
        out.append(entry)
    return out
