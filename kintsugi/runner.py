"""Roll a KB policy out over a bank of episodes: on a backend (:mod:`kintsugi.backends`),
with progress, summaries and the records written to a run directory; and the baselines.

One episode is :func:`kintsugi.episode.run_episode` (importable from here too).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Callable

from .backends import BackendConfig, run_specs
from .domain import EpisodeSpec
from .episode import EpisodeRecord, run_episode

__all__ = ["EpisodeRecord", "default_workers", "kb_digest", "run_bank", "run_baseline", "run_episode", "summarize", "write_records"]

# ------------------------------------------------------------------ banks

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
    keep_states: bool = False,
) -> list[EpisodeRecord]:
    """Run every episode on ``backend`` (a :class:`kintsugi.backends.BackendConfig`; default:
    the local process pool with ``workers``); results come back in bank order whatever the
    backend and worker count. ``on_record`` sees each record as it finishes; ``stats``
    (a :class:`kintsugi.backends.RunStats`) is filled with the backend's timings. ``keep_states``:
    successful episodes keep a light log of their states (:func:`run_episode`)."""
    cfg = backend if backend is not None else BackendConfig(workers=max(1, workers))
    bar = _progress(len(specs), label, progress)

    def finished(rec: EpisodeRecord) -> None:
        bar(rec.success)
        if on_record is not None:
            on_record(rec)

    kw = {"save_states": save_states, "save_traces": save_traces, "keep_states": keep_states}
    out = run_specs(cfg, domain_name, specs, kb_path, episode_kw=kw, on_record=finished, stats=stats)
    bar(None)
    return out


def run_baseline(domain_name: str, name: str, specs: list[EpisodeSpec], *, workers: int = 1, progress: bool = True, backend=None, stats=None) -> list[dict]:
    """Run every episode with the domain's peer baseline ``name`` in worker processes, as
    :func:`run_bank` runs the KB policy (the local pool of ``backend``, default ``workers``
    processes: same scheduling, recycling and clocks); records (dicts with ``wall_s`` and
    ``cpu_s``, the CPU seconds its process spent on it) come back in bank order."""
    from .backends import run_baseline_specs

    cfg = backend if backend is not None else BackendConfig(workers=max(1, workers))
    bar = _progress(len(specs), name, progress)
    out = run_baseline_specs(cfg, domain_name, name, specs, on_record=lambda rec: bar(bool(rec.get("success"))), stats=stats)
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
