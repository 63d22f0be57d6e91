"""Subcommand ``report``: one self-contained HTML file for a run folder."""

from __future__ import annotations

import sys
from pathlib import Path


def cmd_report(args) -> int:
    from .report import run_html, write_html

    text = run_html(args.run_dir, kb=args.kb)
    out = Path(args.output) if args.output else Path(args.run_dir) / "report.html"
    if str(out) == "-":
        sys.stdout.write(text)
        return 0
    write_html(out, text)
    print(f"wrote {out} ({len(text.encode()) / 1e6:.2f} MB)", file=sys.stderr)
    return 0


def register(add) -> None:
    sp = add("report", "write a self-contained HTML report of a run folder (summary, edits, failed episodes with proofs, KB sources)", cmd_report)
    sp.add_argument("run_dir", metavar="RUN_DIR", help="folder written by `kintsugi run --out` or `kintsugi evolve --run-dir`")
    sp.add_argument("-o", "--output", help="HTML file to write (default RUN_DIR/report.html; - for stdout)")
    sp.add_argument("--kb", help="KB whose entry sources to show (default: the run's own KB)")
