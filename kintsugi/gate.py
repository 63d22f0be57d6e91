"""One step of the edit loop: apply a diff, verify it, record the decision, deploy if kept.

The deployed KB file changes only after the ledger has committed the accepted
proposal with its version (one transaction), and then atomically (write to a
temporary file, fsync, rename). A rejected or failing diff leaves the file
byte-for-byte as it was.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from . import ir, provenance
from .edits import KBDiff, apply, kb_sha, write_kb_atomic
from .errors import DiffError
from .ledger import Ledger
from .syntax import format_kb, kb_from_modules, load_modules
from .verifier import Verdict, Verifier


@dataclass
class GateResult:
    proposal_id: int
    decision: str  # kept | verifier_rejected | apply_failed
    #: the verifier's rejection class: apply_failed | execution_failed | budget_exceeded | focused_failed | regression_failed
    reason: str
    message: str
    verdict: Verdict | None = None

    def feedback(self) -> str:
        """Text to feed back to an editor."""
        if self.decision == "kept":
            return f"accepted (proposal {self.proposal_id}).\n{self.verdict.render() if self.verdict else ''}"
        body = self.verdict.render() if self.verdict else self.message
        return f"{self.decision} ({self.reason}) (proposal {self.proposal_id}):\n{body}"


def load_kb(path: str | Path) -> ir.KB:
    return kb_from_modules(load_modules(path))


def gate(kb_path: str | Path, diff: KBDiff, verifier: Verifier, ledger: Ledger, *, name: str, run_id: str | None = None) -> GateResult:
    base = load_kb(kb_path)
    base_text = format_kb(base)
    base_sha = kb_sha(base)
    ledger.init_head(name, base_sha, base_text)
    record = dict(name=name, run_id=run_id, diff=diff.model_dump(), base_sha=base_sha, base_text=base_text, evidence=diff.evidence)
    try:
        cand, audit = apply(base, diff)
    except DiffError as e:
        pid = ledger.record(decision="apply_failed", reason="apply_failed", message=str(e), **record)
        return GateResult(pid, "apply_failed", "apply_failed", str(e))
    verdict = verifier.verify(base, cand)
    cand_text = format_kb(cand)
    metrics = dict(
        metrics_before={"focus": verdict.focus_before.as_dict() if verdict.focus_before else None, "protect": verdict.protect_before.as_dict() if verdict.protect_before else None},
        metrics_after={"focus": verdict.focus_after.as_dict() if verdict.focus_after else None, "protect": verdict.protect_after.as_dict() if verdict.protect_after else None},
    )
    if not verdict.accepted:
        decision = "apply_failed" if verdict.reason == "apply_failed" else "verifier_rejected"
        pid = ledger.record(
            decision=decision, reason=verdict.reason, message=verdict.message, audit=audit.model_dump(),
            cand_sha=audit.new_sha, cand_text=cand_text, eval_episodes=verdict.eval_episodes, **metrics, **record,
        )
        return GateResult(pid, decision, verdict.reason, verdict.message, verdict)
    stamped: dict = {}

    def stamp_with(pid: int) -> tuple[str, str]:
        # L6: every entry the edit added or changed names the proposal that accepted it
        kb = provenance.stamp(cand, provenance.changed_keys(base, cand), pid, diff.op)
        stamped["kb"] = kb
        return kb_sha(kb), format_kb(kb)

    pid = ledger.record(
        decision="kept", reason="", message="", audit=audit.model_dump(), cand_sha=audit.new_sha, cand_text=cand_text,
        eval_episodes=verdict.eval_episodes, stamp=stamp_with, **metrics, **record,
    )
    write_kb_atomic(kb_path, stamped["kb"])
    return GateResult(pid, "kept", "", "", verdict)
