"""Read a run folder (``kintsugi run --out`` or ``kintsugi evolve --run-dir``) for the report.

Only the public files are read: ``summary.json``, ``episodes.jsonl``, ``failed_traces.jsonl``
(each step's ``Decision.to_dict()`` fields), and for evolve/repair runs ``manifest.json`` and
the audit ledger ``ledger.sqlite``. Unknown keys are kept and ignored, so the trace format
may grow.
"""

from __future__ import annotations

import difflib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import EXIT_USAGE, KintsugiError


class ReportError(KintsugiError):
    """A run folder that cannot be reported on (missing, empty or with malformed files)."""

    exit_code = EXIT_USAGE


@dataclass(frozen=True)
class Proposal:
    """One proposal of an evolve/repair run, as the ledger recorded it."""

    id: int
    op: str
    key: str
    decision: str
    reason: str
    message: str
    diff: dict
    unified: str
    before: dict | None
    after: dict | None

    def __post_init__(self) -> None:
        if self.decision not in ("kept", "verifier_rejected", "apply_failed"):
            raise ValueError(f"proposal {self.id}: unknown decision {self.decision!r}")

    @property
    def klass(self) -> str:
        """accepted, apply_failed, verifier_rejected (with the gate's reason when it has one)."""
        return "accepted" if self.decision == "kept" else self.decision


@dataclass(frozen=True)
class RunData:
    path: str
    summary: dict = field(default_factory=dict)
    episodes: tuple[dict, ...] = ()
    failed: tuple[dict, ...] = ()
    manifest: dict = field(default_factory=dict)
    proposals: tuple[Proposal, ...] = ()
    #: (accepted edits, focus success rate) after each accepted edit, starting at 0
    curve: tuple[tuple[int, float], ...] = ()
    kb_path: str | None = None

    @property
    def is_evolve(self) -> bool:
        return bool(self.proposals) or "focus" in self.manifest


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ReportError(f"{path}:{e.lineno}:{e.colno}: invalid JSON: {e.msg}") from None
    except OSError as e:
        raise ReportError(f"cannot read {path}: {e.strerror}") from None


def _jsonl(path: Path) -> list[dict]:
    out = []
    try:
        with open(path, encoding="utf-8") as f:
            for i, line in enumerate(f, 1):
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError as e:
                    raise ReportError(f"{path}:{i}:{e.colno}: invalid JSON line: {e.msg}") from None
                if not isinstance(row, dict):
                    raise ReportError(f"{path}:{i}: each line is a JSON object, got {type(row).__name__}")
                out.append(row)
    except OSError as e:
        raise ReportError(f"cannot read {path}: {e.strerror}") from None
    return out


def _proposals(ledger_path: Path, run_id: str | None) -> tuple[list[Proposal], list[tuple[int, float]]]:
    from ..ledger import Ledger

    ledger = Ledger(ledger_path)
    rows = ledger.proposals(run_id)
    texts: dict[str, str] = {}

    def text(sha: str | None) -> str | None:
        if not sha:
            return None
        if sha not in texts:
            try:
                texts[sha] = ledger.version(sha)["text"]
            except KintsugiError:
                texts[sha] = ""
        return texts[sha]

    out = []
    curve: list[tuple[int, float]] = []
    accepted = 0
    for p in rows:
        d = p["diff"] if isinstance(p["diff"], dict) else {"raw": str(p["diff"])}
        base, cand = text(p["base_sha"]), text(p["cand_sha"])
        unified = ""
        if base is not None and cand is not None:
            unified = "".join(difflib.unified_diff(base.splitlines(True), cand.splitlines(True), f"base {p['base_sha'][:12]}", f"candidate {p['cand_sha'][:12]}", n=2))
        before, after = p.get("metrics_before"), p.get("metrics_after")
        if not curve and isinstance(before, dict) and before.get("focus"):
            f = before["focus"]
            curve.append((0, f["solved"] / max(1, f["total"])))
        if p["decision"] == "kept":
            accepted += 1
            if isinstance(after, dict) and after.get("focus"):
                f = after["focus"]
                curve.append((accepted, f["solved"] / max(1, f["total"])))
        out.append(Proposal(
            int(p["id"]), str(d.get("op", "(unparsed)")), str(d.get("key", "")), p["decision"], p.get("reason") or "",
            p.get("message") or "", d, unified, before if isinstance(before, dict) else None, after if isinstance(after, dict) else None,
        ))
    return out, curve


def _find_kb(run: Path, summary: dict, manifest: dict, kb: str | None) -> str | None:
    if kb:
        if not Path(kb).is_file():
            raise ReportError(f"KB file {kb} does not exist")
        return kb
    active = run / "kb" / "active.kb"
    if active.is_file():
        return str(active)
    for name in (summary.get("kb"), manifest.get("kb"), manifest.get("scaffold")):
        if not name:
            continue
        for base in (Path.cwd(), run, run.parent):
            p = Path(name) if Path(name).is_absolute() else base / name
            if p.is_file():
                return str(p)
    return None


def load_run(run_dir: str | Path, kb: str | None = None) -> RunData:
    """Everything the report shows about one run folder."""
    run = Path(run_dir)
    if not run.is_dir():
        raise ReportError(f"run folder {run_dir} does not exist (give the --out of `kintsugi run` or the --run-dir of `kintsugi evolve`)")
    summary = _json(run / "summary.json") if (run / "summary.json").is_file() else {}
    manifest = _json(run / "manifest.json") if (run / "manifest.json").is_file() else {}
    episodes = _jsonl(run / "episodes.jsonl") if (run / "episodes.jsonl").is_file() else []
    failed = _jsonl(run / "failed_traces.jsonl") if (run / "failed_traces.jsonl").is_file() else []
    proposals: list[Proposal] = []
    curve: list[tuple[int, float]] = []
    if (run / "ledger.sqlite").is_file():
        proposals, curve = _proposals(run / "ledger.sqlite", manifest.get("run_id"))
    if not (summary or episodes or failed or proposals or manifest):
        raise ReportError(f"{run_dir} holds no run records (summary.json, episodes.jsonl, failed_traces.jsonl, ledger.sqlite)")
    for i, ep in enumerate(failed):
        if not isinstance(ep.get("steps", []), list):
            raise ReportError(f"{run / 'failed_traces.jsonl'}:{i + 1}: 'steps' is not a list")
    return RunData(str(run), summary, tuple(episodes), tuple(failed), manifest, tuple(proposals), tuple(curve), _find_kb(run, summary, manifest, kb))
