"""Run folders for the report tests: a real kitchen run with a deliberately broken KB (heat
tasks fail), and a small real evolve run (the replayed cold start on small banks)."""

from __future__ import annotations

import io
from pathlib import Path

from kb_copies import copy_kitchen_kb

ROOT = Path(__file__).resolve().parents[1]
BROKEN_GUARD = "goal(heat, _, _), visited(R), not visited(R)"  # HeatHere can never fire


def broken_kitchen_kb(folder: Path) -> Path:
    kb = copy_kitchen_kb(folder)
    text = kb.read_text(encoding="utf-8")
    assert "goal(heat, _, _) do heat(O, R)" in text
    kb.write_text(text.replace("goal(heat, _, _) do heat(O, R)", BROKEN_GUARD + " do heat(O, R)"), encoding="utf-8")
    return kb


def kitchen_run(folder: Path, bank: str = "smoke") -> Path:
    from kintsugi.registry import get_domain
    from kintsugi.runner import kb_digest, run_bank, summarize, write_records

    folder.mkdir(parents=True, exist_ok=True)
    kb = broken_kitchen_kb(folder)
    specs = get_domain("kitchen").episodes(bank)
    records = run_bank("kitchen", specs, str(kb), workers=1, progress=False)
    summary = summarize(records)
    summary.update(domain="kitchen", bank=bank, kb=str(kb), kb_sha=kb_digest(str(kb)), llm_calls=0, workers=1)
    out = folder / "run"
    write_records(out, records, summary)
    return out


def evolve_run(folder: Path) -> Path:
    from kintsugi.harness.editors import make_editor
    from kintsugi.harness.loop import evolve

    run_dir = folder / "evolve"
    evolve(
        "kitchen", ROOT / "kb/examples/kitchen_scaffold.kb", make_editor(f"replay:{ROOT / 'kb/examples/kitchen_coldstart.jsonl'}"),
        focus="smoke", protect="seed:6-11", run_dir=run_dir, rounds=8, health="steps", smoke=1, workers=1, out=io.StringIO(),
    )
    return run_dir
