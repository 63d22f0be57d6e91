"""Self-contained static HTML reports of runs and decisions.

``kintsugi report RUN_DIR [-o report.html]`` and ``kintsugi solve KB --state S --format html``
write one HTML file that loads nothing from the network: the run summary and per-family
table; for evolve/repair runs the success-vs-accepted-edits plot and every proposal (class,
diff, focus/protect/health figures); every failed episode step by step with each decision's
collapsible proof tree, why-not and observation text; and every KB entry's source,
highlighted, one click away from each proof node that names it.

Traces are embedded as JSON and rendered in the browser only when opened, so a report of a
long run opens as fast as a short one.
"""

from __future__ import annotations

import os
from pathlib import Path

from .collect import Proposal, ReportError, RunData, load_run
from .page import decision_page, run_page, svg_curve
from .sources import EntrySource, entry_sources, highlight_kb

__all__ = [
    "EntrySource", "Proposal", "ReportError", "RunData", "decision_html", "entry_sources", "highlight_kb",
    "load_run", "run_html", "svg_curve", "write_html",
]


def _sources_of(kb_path: str | None):
    if not kb_path:
        return None
    from ..syntax import kb_from_modules, load_modules

    return entry_sources(kb_from_modules(load_modules(kb_path)))


def run_html(run_dir: str | Path, kb: str | None = None) -> str:
    """The report of one run folder as HTML text."""
    run = load_run(run_dir, kb)
    return run_page(run, _sources_of(run.kb_path))


def decision_html(kb, decision, state, *, kb_path: str = "", state_path: str = "") -> str:
    """The report of one decision (``Decision``) on one state (``State``) of a KB (``ir.KB`` or ``Checked``)."""
    kb = getattr(kb, "kb", kb)
    return decision_page(decision.to_dict(), state.to_json(), entry_sources(kb), kb_path, state_path)


def write_html(path: str | Path, text: str) -> Path:
    """Write atomically (a reader never sees half a report)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, p)
    return p
