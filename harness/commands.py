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
from kintsugi.errors import KintsugiError


def cmd_evolve(args) -> int:
    from .editors import make_editor
    from .loop import evolve

    run_dir = args.run_dir or Path("runs") / f"evolve-{args.domain}-{time.strftime('%Y%m%d-%H%M%S')}"
    result = evolve(
        args.domain, args.kb, make_editor(args.editor, api_base=args.api_base, timeout=args.llm_timeout, max_turns=args.max_turns), focus=args.focus, protect=args.protect, run_dir=run_dir,
        rounds=args.rounds, health=args.health, smoke=args.smoke, workers=args.workers, limit=args.limit,
        split=args.split, episodes=args.episodes, allow_heldout=args.allow_heldout, backend=backend_config(args),
    )
    print(json.dumps({"run_dir": str(result.run_dir), "final_focus": list(result.final_focus), "budget": result.budget}, indent=2))
    return 0


def cmd_repair(args) -> int:
    """The search editor in the evolve loop: repair a KB from its failures, without an LLM."""
    from kintsugi.edits import write_kb_atomic
    from kintsugi.gate import load_kb
    from .loop import evolve
    from .search import SearchEditor

    if args.budget_episodes is not None and args.budget_episodes < 1:
        raise KintsugiError("--budget-episodes must be positive")
    run_dir = args.run_dir or Path("runs") / f"repair-{args.domain}-{time.strftime('%Y%m%d-%H%M%S')}"
    editor = SearchEditor(args.seed)
    result = evolve(
        args.domain, args.kb, editor, focus=args.focus, protect=args.protect, run_dir=run_dir, rounds=args.rounds,
        health=args.health, smoke=args.smoke, workers=args.workers, limit=args.limit, budget_episodes=args.budget_episodes,
        split=args.split, episodes=args.episodes, allow_heldout=args.allow_heldout, backend=backend_config(args),
    )
    repaired = Path(result.run_dir) / "kb" / "active.kb"
    if args.output:
        write_kb_atomic(args.output, load_kb(repaired))
    solved, total = result.final_focus
    start = round(result.curve[0][1] * total) if result.curve else 0
    print(json.dumps({
        "run_dir": str(result.run_dir), "kb": str(args.output or repaired), "focus_before": [start, total], "final_focus": [solved, total],
        "budget": result.budget, "screened": sum(r["screened"] for r in editor.stats), "skipped_no_change": sum(r["no_change"] for r in editor.stats),
    }, indent=2))
    return 0 if solved > start or solved == total else 1


def cmd_export(args) -> int:
    from kintsugi.gate import load_kb
    from .export import export_markdown

    sys.stdout.write(export_markdown(load_kb(args.kb)))
    return 0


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
    add_verifier_args(sp)

    sp = add("repair", "repair a KB from its failure traces with the search editor (no LLM); every candidate goes through the gate", cmd_repair)
    sp.add_argument("kb", help="the KB to repair (left unchanged unless -o names it)")
    sp.add_argument("--budget-episodes", type=int, help="stop proposing once the gate has spent this many evaluation episodes")
    sp.add_argument("--rounds", type=int, default=30, help="at most this many proposals (default 30)")
    sp.add_argument("--seed", type=int, default=0, help="search editor seed (permutes candidates of equal rank)")
    sp.add_argument("--run-dir", help="run directory (default runs/repair-...)")
    sp.add_argument("-o", "--output", help="write the repaired KB here (atomically)")
    add_verifier_args(sp)

    sp = add("export", "print a paper-readable Markdown export of a KB grouped by layer", cmd_export)
    sp.add_argument("kb")
