"""Subcommands of the harness: evolve (the editing loop), repair (the loop with the search
editor) and export. The command line (:mod:`kintsugi.cli`) registers them after apply,
verify and gate, with the same verifier options (:func:`kintsugi.commands_edit.add_verifier_args`).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from kintsugi.commands_edit import add_verifier_args, backend_config
from kintsugi.errors import UsageError


#: exit codes of ``kintsugi repair`` beyond the shared ones (:data:`kintsugi.errors.EXIT_CODES`)
REPAIR_EXIT = {0: "the focus bank improved, or was already fully solved (with --rotate: either bank improved)", 1: "no accepted edit improved the focus bank"}

ROTATE_HELP = ("focus and protect banks take turns as the focus: they swap roles when the focus bank has no failure left or the "
               "editor has nothing for its failures; every edit still has to improve the bank that is the focus then without "
               "regressing the other (default: off)")
ROTATE_AFTER_HELP = "with --rotate: also swap after N rejected proposals in a row (default 0: never)"


def _banks(args):
    from kintsugi.commands_edit import _bank_options
    from kintsugi.verifier import Bank

    opts = _bank_options(args)
    return Bank(args.domain, args.focus, args.limit, opts), Bank(args.domain, args.protect, args.limit, opts)


def _gate_verifier(args, gate: str, banks, out):
    """The verifier of the loop's gate: ``local`` = in process (:class:`~.search.rollout.LocalVerifier`:
    the KB compiled once per version, a candidate's rollout stopped once it can no longer pass;
    the same acceptance rule), ``pool`` = the pool-backed :class:`~kintsugi.verifier.Verifier`
    (a worker pool per evaluation, the KB file re-parsed by each). ``local`` needs the local backend."""
    from kintsugi.verifier import Verifier

    backend = backend_config(args)
    if gate == "local" and backend.name != "local":
        raise UsageError(f"--gate local runs episodes in this process; it cannot use --backend {backend.name} (use --gate pool)")
    kw = dict(health=args.health, smoke=args.smoke, workers=args.workers, allow_heldout=args.allow_heldout, backend=backend)
    if gate == "pool":
        return Verifier(args.domain, *banks, **kw)
    return _progress_verifier_class()(args.domain, *banks, out=out, **kw)


def _progress_verifier_class():
    from .search.rollout import LocalVerifier

    class _Progress(LocalVerifier):
        """:class:`LocalVerifier` that says, on ``out``, how far a long evaluation is (every
        ``every`` seconds, only for evaluations that run longer than that)."""

        def __init__(self, *a, out=None, every: float = 10.0, **kw):
            super().__init__(*a, **kw)
            self.out = out or sys.stderr
            self.every = every

        def _rollout(self, kb, bank, order=None, stop=None):
            t0 = time.perf_counter()
            shown = [t0]
            total = len(order) if order is not None else len(bank.specs())

            def watched(recs, left):
                now = time.perf_counter()
                if now - shown[0] >= self.every:
                    shown[0] = now
                    print(f"         ... {bank.name}: {len(recs)}/{total} episodes, {sum(r.success for r in recs)} solved, {now - t0:.0f} s", file=self.out, flush=True)
                return stop(recs, left) if stop is not None else False

            return super()._rollout(kb, bank, order, watched)

    return _Progress


def cmd_evolve(args) -> int:
    from .editors import make_editor
    from .loop import evolve

    if args.rotate_after < 0:
        raise UsageError("--rotate-after must be 0 (never) or positive")
    run_dir = args.run_dir or Path("runs") / f"evolve-{args.domain}-{time.strftime('%Y%m%d-%H%M%S')}"
    banks = _banks(args)
    result = evolve(
        args.domain, args.kb, make_editor(args.editor, api_base=args.api_base, timeout=args.llm_timeout, max_turns=args.max_turns), focus=args.focus, protect=args.protect, run_dir=run_dir,
        rounds=args.rounds, health=args.health, smoke=args.smoke, workers=args.workers, limit=args.limit,
        split=args.split, episodes=args.episodes, allow_heldout=args.allow_heldout, backend=backend_config(args),
        banks=banks, verifier=_gate_verifier(args, args.gate, banks, sys.stderr), rotate=args.rotate, rotate_after=args.rotate_after,
    )
    print(json.dumps({"run_dir": str(result.run_dir), "final_focus": list(result.final_focus), "budget": result.budget}, indent=2))
    return 0


def cmd_repair(args) -> int:
    """The search editor in the evolve loop: repair a KB from its failures, without an LLM."""
    from kintsugi.edits import write_kb_atomic
    from kintsugi.gate import load_kb
    from .loop import evolve
    from .search import SearchEditor
    from .editors import EditorError
    from .search.editor import parse_spec

    if args.search_options and any(p.strip().startswith("seed=") for p in args.search_options.split(",")):
        raise UsageError("--search-options: give the seed with --seed")
    if args.budget_episodes is not None and args.budget_episodes < 1:
        raise UsageError("--budget-episodes must be positive")
    if args.rounds < 1:
        raise UsageError("--rounds must be positive")
    if args.max_accepted is not None and args.max_accepted < 1:
        raise UsageError("--max-accepted must be positive")
    if args.rotate_after < 0:
        raise UsageError("--rotate-after must be 0 (never) or positive")
    try:
        editor = parse_spec(f"seed={args.seed},{args.search_options}") if args.search_options else SearchEditor(args.seed)
    except EditorError as e:
        raise UsageError(f"--search-options: {e}") from None
    load_kb(args.kb)  # a missing or broken KB is an error before anything is written
    gate = args.gate or ("local" if backend_config(args).name == "local" else "pool")
    run_dir = args.run_dir or Path("runs") / f"repair-{args.domain}-{time.strftime('%Y%m%d-%H%M%S')}"
    banks = _banks(args)
    verifier = _gate_verifier(args, gate, banks, sys.stderr)
    print(f"repair {args.kb}: domain {args.domain}, focus {args.focus}, protect {args.protect}, gate {gate}"
          f"{', at most ' + str(args.budget_episodes) + ' evaluation episodes' if args.budget_episodes else ''}; run directory {run_dir}", file=sys.stderr, flush=True)
    result = evolve(
        args.domain, args.kb, editor, focus=args.focus, protect=args.protect, run_dir=run_dir, rounds=args.rounds,
        health=args.health, smoke=args.smoke, workers=args.workers, limit=args.limit, budget_episodes=args.budget_episodes,
        split=args.split, episodes=args.episodes, allow_heldout=args.allow_heldout, backend=backend_config(args),
        banks=banks, max_accepted=args.max_accepted, verifier=verifier, rotate=args.rotate, rotate_after=args.rotate_after,
    )
    repaired = Path(result.run_dir) / "kb" / "active.kb"
    if args.output:
        write_kb_atomic(args.output, load_kb(repaired))
    solved, total = result.final_focus
    start = round(result.curve[0][1] * total) if result.curve else 0
    print(json.dumps({
        "run_dir": str(result.run_dir), "kb": str(args.output or repaired), "gate": gate, "focus_before": [start, total], "final_focus": [solved, total],
        "budget": result.budget, "screened": sum(r["screened"] for r in editor.stats), "skipped_no_change": sum(r["no_change"] for r in editor.stats),
        "stopped_early": len(getattr(verifier, "stopped_early", ())),
    }, indent=2))
    improved = solved > start or solved == total or (args.rotate and result.budget.get("accepted", 0) > 0)  # an accepted edit improved one bank
    return 0 if improved else 1


def cmd_export(args) -> int:
    from kintsugi.gate import load_kb
    from .export import export_markdown

    sys.stdout.write(export_markdown(load_kb(args.kb)))
    return 0


GATE_HELP = ("the gate's verifier: local = episodes in this process, the KB compiled once per version, a candidate's rollout "
             "stopped once it can no longer pass (the same acceptance rule and ledger records; an environment step that hangs is "
             "not killed, the episode wall budget is checked between steps); pool = a worker pool per evaluation")


def register(add) -> None:
    """evolve, repair, export."""
    sp = add("evolve", "the editing loop: verify, summarize, propose one KBDiff, gate it; repeat", cmd_evolve)
    sp.add_argument("--kb", required=True, help="starting KB (e.g. kb/<domain>/scaffold.kb)")
    sp.add_argument("--editor", required=True, help="litellm:<model> | replay:<proposals.jsonl> | mock:<responses.jsonl> | search[:seed=N]")
    sp.add_argument("--rounds", type=int, default=20)
    sp.add_argument("--run-dir", help="sandbox run directory (default runs/evolve-...)")
    sp.add_argument("--api-base", help="litellm editor: an OpenAI-compatible server to send the requests to, e.g. http://127.0.0.1:8765/v1 "
                    "with --editor litellm:openai/<alias> (no provider key needed or sent; default $KINTSUGI_LITELLM_API_BASE)")
    sp.add_argument("--llm-timeout", type=float, help="litellm editor: seconds per model request (default 120); a request that times out is retried, then the run stops (exit 1)")
    sp.add_argument("--max-turns", type=int, help="litellm editor: model turns per round before the round counts as no diff (default 12)")
    sp.add_argument("--gate", choices=("pool", "local"), default="pool", help=GATE_HELP + " (default pool)")
    sp.add_argument("--rotate", action="store_true", help=ROTATE_HELP)
    sp.add_argument("--rotate-after", type=int, default=0, metavar="N", help=ROTATE_AFTER_HELP)
    add_verifier_args(sp)

    sp = add("repair", "repair a KB from its failure traces with the search editor (no LLM); every candidate goes through the gate", cmd_repair)
    sp.epilog = "repair exit codes:\n" + "\n".join(f"  {c:>3}  {t}" for c, t in REPAIR_EXIT.items()) + "\n" + (sp.epilog or "")
    sp.add_argument("--gate", choices=("local", "pool"), help=GATE_HELP + " (default local with the local backend, else pool)")
    sp.add_argument("--max-accepted", type=int, help="stop after this many accepted edits")
    sp.add_argument("kb", help="the KB to repair (left unchanged unless -o names it)")
    sp.add_argument("--budget-episodes", type=int, help="stop proposing once the gate has spent this many evaluation episodes")
    sp.add_argument("--rounds", type=int, default=30, help="at most this many proposals (default 30)")
    sp.add_argument("--seed", type=int, default=0, help="search editor seed (permutes candidates of equal rank)")
    sp.add_argument("--search-options", default="", metavar="K=V,...",
                    help="the search editor's other options, as after `search:` in evolve's --editor (e.g. key_penalty=2,threshold_demotion=key)")
    sp.add_argument("--run-dir", help="run directory (default runs/repair-...)")
    sp.add_argument("-o", "--output", help="write the repaired KB here (atomically)")
    sp.add_argument("--rotate", action="store_true", help=ROTATE_HELP)
    sp.add_argument("--rotate-after", type=int, default=0, metavar="N", help=ROTATE_AFTER_HELP)
    add_verifier_args(sp)

    sp = add("export", "print a paper-readable Markdown export of a KB grouped by layer", cmd_export)
    sp.add_argument("kb")
