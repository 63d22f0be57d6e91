"""Roll a KB policy out in a domain: one episode, or a whole bank over a process pool.

The loop is the same everywhere: the adapter's S0 raw facts plus the previous
step's L0 fields form the state, the engine decides, the ground skill binding goes
to the environment. Success is the environment's own signal. No LLM is called.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

from .budgets import DEFAULT_BUDGETS, Budgets, call_guarded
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

    def summary_dict(self) -> dict:
        d = asdict(self)
        d.pop("steps_log")
        return d


def run_episode(
    engine: Engine,
    domain: Domain,
    spec: EpisodeSpec,
    *,
    keep_log: bool = True,
    save_states: str | None = None,
    save_traces: str = "failed",
    budgets: Budgets | None = DEFAULT_BUDGETS,
) -> EpisodeRecord:
    """Roll one episode out. Decisions are taken without proofs (the choice is the same);
    when the episode fails (or always, with ``save_traces="all"``) and ``keep_log`` is set,
    every step is decided again with its proof trace (and why-not on the last state)."""
    t0 = time.perf_counter()
    engine_s = env_s = 0.0
    steps: list[tuple[State, dict]] = []
    rec = EpisodeRecord(spec.episode_id, spec.family, False, 0)
    env = None
    try:
        t = time.perf_counter()
        env = domain.make_env(spec)
        obs = env.reset()
        env_s += time.perf_counter() - t
        prev: tuple = ()
        for step in range(spec.horizon):
            if budgets is not None and budgets.episode_s is not None and time.perf_counter() - t0 > budgets.episode_s:
                raise BudgetError(
                    f"episode wall budget exceeded: {time.perf_counter() - t0:.1f} s after {step} steps (--episode-budget {budgets.episode_s:g})",
                    budget="episode_wall",
                )
            t = time.perf_counter()
            state = State.of(obs.facts, prev)
            decision = call_guarded(engine, budgets, lambda: engine.decide(state, validate=step == 0, trace=False))
            engine_s += time.perf_counter() - t
            entry: dict[str, Any] = {"step": step, "status": decision.status}
            if obs.text:
                entry["observation"] = obs.text  # the text the decided state came from (reports, `kintsugi trace`)
            if save_states:
                folder = Path(save_states) / spec.episode_id.replace("/", "_")
                folder.mkdir(parents=True, exist_ok=True)
                saved = {**state.to_json(), "decision": {"status": decision.status, "action": decision.action, "rule_key": decision.rule_key, "calls": [c.render() for c in decision.calls]}}
                (folder / f"step_{step:03d}.json").write_text(json.dumps(saved, indent=1) + "\n", encoding="utf-8")
            if decision.failed_effects and steps:  # the previous step's expectation failed
                steps[-1][1]["effect_failed"] = list(decision.failed_effects)
                rec.effect_failures += 1
            steps.append((state, entry))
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
            entry.update(rule=decision.rule_key, action=decision.action, calls=[c.render() for c in decision.calls], feedback=result.feedback, invalid=bool(result.invalid))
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
        rec.steps_log = _explain_steps(engine, steps, budgets)
    rec.wall_s = time.perf_counter() - t0
    return rec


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
        out.append(entry)
    return out


# ------------------------------------------------------------------ banks

_WORKER: dict[str, Any] = {}


def _init_worker(domain_name: str, kb_path: str, save_states: str | None = None, save_traces: str = "failed") -> None:
    from .registry import get_domain

    _WORKER["domain"] = get_domain(domain_name)
    _WORKER["engine"] = Engine.from_file(kb_path)
    _WORKER["save_states"] = save_states
    _WORKER["save_traces"] = save_traces


def _work(spec: EpisodeSpec) -> EpisodeRecord:
    return run_episode(_WORKER["engine"], _WORKER["domain"], spec, save_states=_WORKER.get("save_states"), save_traces=_WORKER.get("save_traces", "failed"))


def _baseline_work(args) -> dict:
    name, spec = args
    return _WORKER["domain"].baselines()[name](spec)


def kb_digest(path: str) -> str:
    from .syntax import format_kb, kb_from_modules, load_modules

    text = format_kb(kb_from_modules(load_modules(path)))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_bank(
    domain_name: str,
    specs: list[EpisodeSpec],
    kb_path: str,
    *,
    workers: int = 1,
    progress: bool = True,
    label: str = "kb",
    save_states: str | None = None,
    save_traces: str = "failed",
    backend=None,
    on_record: Callable | None = None,
    stats=None,
) -> list[EpisodeRecord]:
    """Run every episode on ``backend`` (a :class:`kintsugi.backends.BackendConfig`; default:
    the local process pool with ``workers``); results come back in bank order whatever the
    backend and worker count. ``on_record`` sees each record as it finishes; ``stats``
    (a :class:`kintsugi.backends.RunStats`) is filled with the backend's timings."""
    from .backends import BackendConfig, run_specs

    cfg = backend if backend is not None else BackendConfig(workers=max(1, workers))
    bar = _progress(len(specs), label, progress)

    def finished(rec: EpisodeRecord) -> None:
        bar(rec.success)
        if on_record is not None:
            on_record(rec)

    out = run_specs(cfg, domain_name, specs, kb_path, episode_kw={"save_states": save_states, "save_traces": save_traces}, on_record=finished, stats=stats)
    bar(None)
    return out


def run_baseline(domain_name: str, name: str, specs: list[EpisodeSpec], *, workers: int = 1, progress: bool = True) -> list[dict]:
    from .registry import get_domain

    domain = get_domain(domain_name)
    _WORKER["domain"] = domain
    bar = _progress(len(specs), name, progress)
    out: list[dict] = []
    if workers <= 1:
        for spec in specs:
            out.append(domain.baselines()[name](spec))
            bar(bool(out[-1].get("success")))
    else:
        ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        with ctx.Pool(workers) as pool:
            for rec in pool.imap(_baseline_work, [(name, s) for s in specs], chunksize=1):
                out.append(rec)
                bar(bool(rec.get("success")))
    bar(None)
    return out


def _progress(total: int, label: str, enabled: bool) -> Callable[[bool | None], None]:
    if not enabled:
        return lambda ok: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=label, unit="ep", file=sys.stderr, dynamic_ncols=True, leave=True)
    solved = [0]

    def tick(ok: bool | None) -> None:
        if ok is None:
            bar.close()
            return
        solved[0] += int(ok)
        bar.set_postfix_str(f"solved {solved[0]}/{bar.n + 1}")
        bar.update(1)

    return tick


def summarize(records: list, *, wall_s: float | None = None) -> dict:
    """solved/total, success rate, mean steps, per-family table. Works for EpisodeRecord or dicts."""

    def get(r, k, default=None):
        return r.get(k, default) if isinstance(r, dict) else getattr(r, k, default)

    total = len(records)
    solved = [r for r in records if get(r, "success")]
    fams: dict[str, dict] = {}
    for r in records:
        f = fams.setdefault(get(r, "family") or "all", {"solved": 0, "total": 0, "steps": 0})
        f["total"] += 1
        if get(r, "success"):
            f["solved"] += 1
            f["steps"] += get(r, "steps", 0)
    per_family = {
        k: {
            "solved": v["solved"],
            "total": v["total"],
            "success_rate": round(v["solved"] / v["total"], 4) if v["total"] else 0.0,
            "mean_steps": round(v["steps"] / v["solved"], 2) if v["solved"] else None,
        }
        for k, v in sorted(fams.items())
    }
    out = {
        "solved": len(solved),
        "total": total,
        "errored": sum(1 for r in records if get(r, "error")),
        "success_rate": round(len(solved) / total, 4) if total else 0.0,
        "mean_steps": round(sum(get(r, "steps", 0) for r in solved) / len(solved), 2) if solved else None,
        "per_family": per_family,
    }
    engine_s = sum(get(r, "engine_s", 0.0) or 0.0 for r in records)
    env_s = sum(get(r, "env_s", 0.0) or 0.0 for r in records)
    if engine_s or env_s:
        out["engine_s"] = round(engine_s, 3)
        out["env_s"] = round(env_s, 3)
        out["engine_share"] = round(engine_s / (engine_s + env_s), 4) if engine_s + env_s else None
    if wall_s is not None:
        out["wall_s"] = round(wall_s, 2)
    return out


def write_records(out_dir: str | Path, records: list[EpisodeRecord], summary: dict) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "episodes.jsonl", "w", encoding="utf-8") as f:
        for r in records:
            f.write(json.dumps(r.summary_dict(), sort_keys=True) + "\n")
    with open(out / "failed_traces.jsonl", "w", encoding="utf-8") as f:
        for r in records:
            if not r.success:
                f.write(json.dumps({"episode_id": r.episode_id, "family": r.family, "error": r.error, "steps": r.steps_log}, sort_keys=True) + "\n")
    if any(r.success and r.steps_log for r in records):  # run --save-traces all
        with open(out / "traces.jsonl", "w", encoding="utf-8") as f:
            for r in records:
                f.write(json.dumps({"episode_id": r.episode_id, "family": r.family, "success": r.success, "error": r.error, "steps": r.steps_log}, sort_keys=True) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return out


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))
