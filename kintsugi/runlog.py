"""Crash-safe run folders, so ``kintsugi run --resume RUN_DIR`` can finish an interrupted run.

A run folder holds ``run.json`` (what was asked: domain, bank, bank options, KB and its
digest) written before the first episode, and ``episodes.jsonl`` with one record per
line appended (and flushed) as each episode finishes, in completion order. Step logs
(proof traces) of finished episodes go to ``steps.partial.jsonl`` the same way. When the
run completes, :func:`kintsugi.runner.write_records` rewrites ``episodes.jsonl`` in bank
order next to the trace files and the summary, and the partial file is removed.

Resuming reads both files back, skips a torn last line, and runs only the episodes that
have no record, so the finished folder equals the one an uninterrupted run writes
(timings aside).
"""

from __future__ import annotations

import json
import os
from dataclasses import fields
from pathlib import Path
from typing import Any, Iterable

from .errors import DomainError

MANIFEST = "run.json"
EPISODES = "episodes.jsonl"
PARTIAL = "steps.partial.jsonl"
#: what a resumed run takes from run.json (bank options and trace mode included)
RESUMED = ("domain", "bank", "kb", "limit", "split", "episodes", "s0", "save_traces")


class RunLog:
    """Appends records to a run folder as episodes finish."""

    def __init__(self, out_dir: str | Path, manifest: dict[str, Any], *, fresh: bool = True, done: Iterable = ()):
        """``fresh``: a new run (old records in the folder are dropped); else a resumed one,
        whose files are rewritten with the ``done`` records (dropping a torn last line)."""
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        if fresh:
            (self.dir / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n", encoding="utf-8")
        self._episodes = open(self.dir / EPISODES, "w", encoding="utf-8")
        self._steps = open(self.dir / PARTIAL, "w", encoding="utf-8")
        for rec in done:
            self.append(rec)

    def append(self, rec) -> None:
        self._episodes.write(json.dumps(rec.summary_dict(), sort_keys=True) + "\n")
        self._episodes.flush()
        if rec.steps_log:
            self._steps.write(json.dumps({"episode_id": rec.episode_id, "steps": rec.steps_log}, sort_keys=True) + "\n")
            self._steps.flush()

    def close(self, *, finished: bool) -> None:
        self._episodes.close()
        self._steps.close()
        if finished:
            try:
                os.unlink(self.dir / PARTIAL)
            except FileNotFoundError:
                pass


def read_manifest(run_dir: str | Path) -> dict[str, Any]:
    path = Path(run_dir) / MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DomainError(f"{run_dir} is not a resumable run folder: it has no {MANIFEST} (runs started by `kintsugi run` write one)") from None
    except json.JSONDecodeError as e:
        raise DomainError(f"{path}: not valid JSON ({e.msg})") from None
    missing = [k for k in ("domain", "bank", "kb", "kb_sha") if k not in data]
    if missing:
        raise DomainError(f"{path}: missing {', '.join(missing)}")
    return data


def _lines(path: Path) -> list[dict]:
    out = []
    if not path.exists():
        return out
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            continue  # the line a killed run was writing
        if isinstance(obj, dict) and "episode_id" in obj:
            out.append(obj)
    return out


def load_done(run_dir: str | Path) -> dict[str, Any]:
    """Records already in a run folder, by episode id, with their step logs."""
    from .runner import EpisodeRecord

    d = Path(run_dir)
    steps: dict[str, list] = {}
    for name in ("failed_traces.jsonl", "traces.jsonl", PARTIAL):
        for obj in _lines(d / name):
            if obj.get("steps"):
                steps[obj["episode_id"]] = obj["steps"]
    names = {f.name for f in fields(EpisodeRecord)}
    done: dict[str, Any] = {}
    for obj in _lines(d / EPISODES):
        try:
            rec = EpisodeRecord(**{k: v for k, v in obj.items() if k in names and k != "steps_log"})
        except TypeError:
            continue
        rec.steps_log = steps.get(rec.episode_id, [])
        done[rec.episode_id] = rec
    return done
