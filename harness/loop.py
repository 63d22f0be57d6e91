"""The agentic editing loop: Verify -> Summarize -> Localize -> Propose -> Apply -> Verify.

One typed KBDiff per round; the gate (kintsugi.gate) decides and the ledger records every
decision. The deployed KB lives in the sandbox (kb/active.kb) and changes only when the
gate accepts.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from kintsugi import ir
from kintsugi.edits import kb_sha, parse_diff
from kintsugi.errors import DiffError
from kintsugi.gate import gate, load_kb
from kintsugi.ledger import Ledger, manifest
from kintsugi.syntax import format_kb
from kintsugi.domain import BankOptions
from kintsugi.verifier import Bank, Verifier, guard_heldout, measure

from .editor_base import NO_DIFF, Editor, EditorError, Round
from .evidence import FILE_NAME as POINTS_FILE, failure_points, kept_points, write_points
from .export import export_markdown
from .sandbox import Sandbox
from .summaries import bank_summary


@dataclass
class RoundLog:
    round: int
    op: str
    key: str
    decision: str
    reason: str
    focus_before: int | None
    focus_after: int | None
    total: int | None
    message: str = ""
    #: episodes of the focus bank ``focus_after`` counts: ``total`` for a complete measurement,
    #: fewer when the gate stopped the candidate's rollout early (``focus_after`` is then a
    #: partial count, not the candidate's measurement)
    focus_episodes: int | None = None
    stopped_early: bool = False


@dataclass
class EvolveResult:
    run_dir: Path
    rounds: list[RoundLog] = field(default_factory=list)
    curve: list[tuple[int, float]] = field(default_factory=list)  # (accepted edits, focus success rate)
    budget: dict = field(default_factory=dict)
    final_focus: tuple[int, int] = (0, 0)


def _contract_text(kb: ir.KB) -> str:
    return "\n".join(e.dsl() for e in kb.entries if e.layer == "S0") + "\n"


def evolve(
    domain: str,
    scaffold: str | Path,
    editor: Editor,
    *,
    focus: str,
    protect: str,
    run_dir: str | Path,
    rounds: int = 20,
    health: str | None = None,
    smoke: int = 3,
    workers: int = 1,
    limit: int | None = None,
    split: str | None = None,
    episodes: int | None = None,
    allow_heldout: bool = False,
    backend=None,
    budget_episodes: int | None = None,
    banks: tuple[Bank, Bank] | None = None,
    max_accepted: int | None = None,
    out=None,
    verifier: Verifier | None = None,
    rotate: bool = False,
    rotate_after: int = 0,
) -> EvolveResult:
    """``verifier``: a ready verifier over ``banks`` (e.g. :class:`.search.rollout.LocalVerifier`);
    default: a :class:`Verifier` built from the arguments.

    ``rotate``: the two banks take turns as the focus. They swap roles when the focus bank has
    no failure left and the protect bank has some, or when the editor has no proposal for the
    focus bank's failures; with ``rotate_after`` > 0, also after that many rejected proposals
    in a row (measured: on the TextCraft repairs a swap after 4 rejections lost a repair the
    unswapped run made, and gained none). Either way the gate is the same: an edit is kept
    only if it improves the bank that is the focus now and does not regress the other, so
    both banks only ever gain. Meant for repairs, where the protect bank's failures are as
    much the fault's as the focus bank's; the held-out bank stays out of the loop. The
    verifier is handed back with its own roles."""
    out = out or sys.stderr  # looked up now: a replaced sys.stderr (tests, notebooks) is honoured
    # refuse held-out tuning before anything is written
    guard_heldout(*(banks or (Bank(domain, focus, limit, BankOptions(split, episodes)), Bank(domain, protect, limit, BankOptions(split, episodes)))), allow_heldout)
    run_dir = Path(run_dir).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    kb = load_kb(scaffold)
    verify_cmd = (
        f"kintsugi verify --domain {domain} --kb kb/active.kb --candidate CANDIDATE.kb --focus {focus} --protect {protect}"
        + (f" --health {health}" if health else "")
    )
    box = Sandbox.create(run_dir, kb, contract=_contract_text(kb), verify_command=verify_cmd)
    ledger = Ledger(run_dir / "ledger.sqlite")
    name = f"{domain}"
    man = manifest(domain=domain, scaffold=str(scaffold), focus=focus, protect=protect, health=health, editor=editor.name, model=editor.model, rounds=rounds, split=split, episodes=episodes, allow_heldout=allow_heldout)
    run_id = ledger.start_run(man)
    options = BankOptions(split=split, episodes=episodes)
    focus_bank, protect_bank = banks or (Bank(domain, focus, limit, options), Bank(domain, protect, limit, options))
    if verifier is None:
        verifier = Verifier(
            domain, focus_bank, protect_bank,
            health=health, smoke=smoke, workers=workers, allow_heldout=allow_heldout, backend=backend,
        )
    result = EvolveResult(run_dir)

    def current_records():
        active = load_kb(box.kb_path)
        m, _n = verifier._evaluate(active, verifier.focus)
        return active, m

    def run_verifier() -> str:
        active = load_kb(box.kb_path)
        verifier._evaluate(active, verifier.focus)
        recs = verifier.records[(format_kb(active), verifier.focus.name)]
        text = bank_summary(recs, verifier.focus.name)
        # the focus bank's own rollouts only: its failures and, when their states were kept, its successes
        write_points(run_dir / "summaries" / POINTS_FILE, failure_points(recs) + kept_points(recs))
        return text

    rot_episodes = [0]  # the incumbent's measurements taken for rotate's decisions (counted in the budget)

    def fails(bank: Bank) -> int:
        m, n = verifier._evaluate(load_kb(box.kb_path), bank)
        rot_episodes[0] += n
        return m.total - m.solved

    def write_summary(k: int) -> None:
        summary = run_verifier()
        (run_dir / "summaries" / f"round_{k:03d}.md").write_text(summary, encoding="utf-8")
        (run_dir / "summaries" / "latest.md").write_text(summary, encoding="utf-8")

    def swap(k: int, why: str) -> None:
        nonlocal rejected_run
        rotations.append(_swap(verifier, box, k, why, out))
        rejected_run = 0
        fails(verifier.focus)  # re-measured with the successful episodes' states (counted)
        write_summary(k)

    active, m0 = current_records()
    result.curve.append((0, m0.solved / max(1, m0.total)))
    print(f"round 0: scaffold {kb_sha(active)[:12]}: focus {focus} solved {m0.solved}/{m0.total}", file=out)
    accepted = 0
    feedback = ""
    editor_error: dict | None = None
    rejected_run = 0  # rejected proposals in a row, since the last acceptance or swap
    swapped_empty = False  # the last swap was for want of a proposal: a second one ends the run
    rotations: list[dict] = []
    try:
        for k in range(1, rounds + 1):
            if budget_episodes is not None and ledger.budget(run_id)["eval_episodes"] + rot_episodes[0] >= budget_episodes:
                print(f"round {k}: the episode budget ({budget_episodes}) is spent", file=out)
                break
            if max_accepted is not None and accepted >= max_accepted:
                print(f"round {k}: {accepted} edits accepted, the limit", file=out)
                break
            write_summary(k)
            if rotate and fails(verifier.protect):
                focus_fails = fails(verifier.focus)
                if not focus_fails or 0 < rotate_after <= rejected_run:
                    swap(k, "the focus bank has no failure left" if not focus_fails else f"{rejected_run} rejections in a row")
                    swapped_empty = False
            box.write_vocabulary(load_kb(box.kb_path))
            try:
                proposal = editor.propose(Round(k, box, feedback, run_verifier))
                if proposal is None and rotate and not swapped_empty and fails(verifier.protect):
                    swap(k, "no proposal for the focus bank's failures")
                    swapped_empty = True
                    proposal = editor.propose(Round(k, box, feedback, run_verifier))
            except EditorError as e:  # the model failed (timeouts, server down, bad key): no proposal this round
                editor_error = {"round": k, "error": str(e)}
                print(f"round {k}: the editor failed, the run stops: {e}", file=out)
                break
            if proposal is None:
                print(f"round {k}: the editor has no more proposals", file=out)
                break
            before = verifier._evaluate(load_kb(box.kb_path), verifier.focus)[0]
            try:
                diff = parse_diff(proposal if isinstance(proposal, (str, dict)) else json.dumps(proposal))
            except DiffError as e:
                if proposal == NO_DIFF:  # say so, not "not valid JSON"
                    e = DiffError(f"no KBDiff: no submit_diff call within the turn limit ({getattr(editor, 'max_turns', '?')} model turns); end each round with submit_diff")
                base = load_kb(box.kb_path)
                ledger.init_head(name, kb_sha(base), format_kb(base))
                pid = ledger.record(
                    name=name, run_id=run_id, diff={"raw": proposal if isinstance(proposal, str) else json.dumps(proposal)},
                    decision="apply_failed", reason="apply_failed", message=str(e), base_sha=kb_sha(base), base_text=format_kb(base),
                )
                feedback = f"apply_failed (proposal {pid}): {e}"
                log = RoundLog(k, "?", "?", "apply_failed", "apply_failed", before.solved, None, before.total, str(e))
                result.rounds.append(log)
                print(f"round {k}: unparseable proposal: apply_failed: {str(e)[:200]}", file=out)
                continue
            g = gate(box.kb_path, diff, verifier, ledger, name=name, run_id=run_id)
            fa = g.verdict.focus_after if g.verdict else None
            after = fa.solved if fa else None
            ran = fa.total if fa else None
            partial = ran is not None and ran < before.total
            log = RoundLog(k, diff.op, diff.key, g.decision, g.reason, before.solved, after, before.total, g.message, ran, partial)
            result.rounds.append(log)
            shown = _focus_shown(before, fa, partial, getattr(verifier, "health", None))
            print(f"round {k}: {diff.op} {diff.key}: {g.decision}{' (' + g.reason + ')' if g.reason else ''}; focus {shown}", file=out)
            rejected_run = 0 if g.decision == "kept" else rejected_run + 1
            if g.decision == "kept":
                swapped_empty = False
                accepted += 1
                m = g.verdict.focus_after  # type: ignore[union-attr]
                result.curve.append((accepted, m.solved / max(1, m.total)))
            elif g.message and g.decision == "apply_failed":
                for line in _reason_lines(g.message):
                    print(f"         {line}", file=out)
            feedback = g.feedback()
    finally:
        if len(rotations) % 2:  # the caller's verifier ends as it came, also when a round raises: its focus bank the focus
            verifier.focus, verifier.protect = verifier.protect, verifier.focus
            print(f"final: the banks take their roles back: focus {verifier.focus.name}, protect {verifier.protect.name}", file=out)
    active, mf = current_records()
    result.final_focus = (mf.solved, mf.total)
    result.budget = ledger.budget(run_id)
    if rotate:
        result.budget["eval_episodes"] += rot_episodes[0]
        result.budget["rotation_episodes"] = rot_episodes[0]
    if rotations:
        man["rotations"] = rotations
    man.update(editor_accounting=editor.accounting(), final_sha=kb_sha(active), final_focus={"solved": mf.solved, "total": mf.total}, budget=result.budget, finished=time.time())
    if editor_error:
        man["editor_error"] = editor_error
    ledger.update_run(run_id, man)
    (run_dir / "manifest.json").write_text(json.dumps({"run_id": run_id, **man}, indent=2, sort_keys=True, default=str) + "\n", encoding="utf-8")
    (run_dir / "budget.json").write_text(json.dumps(result.budget, indent=2) + "\n", encoding="utf-8")
    (run_dir / "rounds.jsonl").write_text("".join(json.dumps(r.__dict__) + "\n" for r in result.rounds), encoding="utf-8")
    (run_dir / "final_kb.md").write_text(export_markdown(active), encoding="utf-8")
    if getattr(editor, "transcripts", None):
        (run_dir / "transcripts.json").write_text(json.dumps(editor.transcripts, indent=1, default=str) + "\n", encoding="utf-8")
    plot_curve(result.curve, run_dir / "success_vs_edits.png", title=f"{domain} cold start: focus {focus}")
    b = result.budget
    print(f"final: focus {focus} solved {mf.solved}/{mf.total}", file=out)
    print(f"{'attempted':>10} {'apply failed':>13} {'verifier rejected':>18} {'accepted':>9} {'eval episodes':>14}", file=out)
    print(f"{b['attempted']:>10} {b['apply_failed']:>13} {b['verifier_rejected']:>18} {b['accepted']:>9} {b['eval_episodes']:>14}", file=out)
    if editor_error:  # everything up to the failed round is written; the caller gets the error
        err = EditorError(f"round {editor_error['round']}: {editor_error['error']} (the rounds before it are in {run_dir})")
        err.result = result  # type: ignore[attr-defined]
        raise err
    return result


def _swap(verifier: Verifier, box: Sandbox, k: int, why: str, out) -> dict:
    """The protect bank becomes the focus and the focus bank the protect bank (evolve's
    ``rotate``). The incumbent's measurement of the new focus bank is re-run when it was
    taken without the successful episodes' states (a protect measurement keeps none), so the
    editor sees the new focus bank's kept points too."""
    verifier.focus, verifier.protect = verifier.protect, verifier.focus
    verifier.drop_stateless(load_kb(box.kb_path), verifier.focus)
    row = {"round": k, "focus": verifier.focus.name, "protect": verifier.protect.name, "why": why}
    print(f"round {k}: the banks swap roles ({why}): focus {verifier.focus.name}, protect {verifier.protect.name}", file=out)
    return row


def _focus_shown(before, after, partial: bool, health: str | None) -> str:
    """The round's focus figures: ``10/30 -> 12/30`` for a complete measurement; for a
    rollout the gate stopped early (:class:`.search.rollout.LocalVerifier`) the episodes it ran
    and the bound that stopped it, not the partial count as if it were the measurement."""
    if after is None:
        return f"{before.solved}/{before.total}"
    if not partial:
        return f"{before.solved}/{before.total} -> {after.solved}/{after.total}"
    bound = "cannot reach" if health else "cannot exceed"
    return f"{before.solved}/{before.total} -> stopped after {after.total} of {before.total} episodes ({after.solved} solved): {bound} {before.solved}/{before.total}"


def _reason_lines(message: str, limit: int = 3) -> list[str]:
    """The lines of an applier message that say what is wrong (diagnostics, not the preamble)."""
    lines = [l for l in message.splitlines() if l.strip()]
    diags = [l.strip() for l in lines if "error[" in l or l.strip().startswith("= note")]
    return [l[:200] for l in (diags or lines)[:limit]]


def plot_curve(curve: list[tuple[int, float]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=120)
    xs = [c[0] for c in curve]
    ys = [100 * c[1] for c in curve]
    ax.step(xs, ys, where="post", marker="o")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("accepted edits")
    ax.set_ylabel("focus success (%)")
    ax.set_ylim(-2, 102)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
