"""How fast the HTML report of a 200-episode run opens in Chromium.

The run: kitchen seeds 0..198 with a deliberately broken KB (HeatHere can never fire, so
every heat episode fails and is traced step by step) plus one real failed MetaWorld
episode (pick-place-v3, train seed 0, a KB whose grasp point is 25 cm above the object:
the hand never closes on it and the episode runs its 500 steps). The report is opened
``--repeat`` times in headless Chromium (Debian's package, through Playwright, fresh
profile, every non-file request refused); load is the page's own navigation timing,
ready is when its script has run. Then the MetaWorld episode and its last step are
expanded, as a user would.

    nice -n 10 python benchmarks/report/bench_report.py [--out runs/report-bench] [--screenshot docs/report.png]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
KITCHEN_BUG = ("goal(heat, _, _) do heat(O, R)", "goal(heat, _, _), visited(R), not visited(R) do heat(O, R)")
METAWORLD_BUG = ("off(pick_place_v3, grip, obj1, 0, 0, 30)", "off(pick_place_v3, grip, obj1, 0, 0, 250)")


def broken_copy(src_files: dict[str, Path], dest: Path, target: str, bug: tuple[str, str]) -> None:
    for rel, src in src_files.items():
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, dest / rel)
    text = (dest / target).read_text(encoding="utf-8")
    if bug[0] not in text:
        sys.exit(f"the KB changed: {bug[0]!r} is not in {target}; update this benchmark")
    (dest / target).write_text(text.replace(bug[0], bug[1]), encoding="utf-8")


def kintsugi(*args: str) -> None:
    env = dict(os.environ, LITELLM_LOCAL_MODEL_COST_MAP="True", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    subprocess.run([sys.executable, "-m", "kintsugi.cli", *args], check=True, env=env)


def make_run(out: Path, kitchen_episodes: int) -> Path:
    from kintsugi.runner import summarize

    kbs = out / "kbs"
    kitchen = ("kb/examples/kitchen.kb", "kb/examples/kitchen_scaffold.kb", "domains/kitchen/contract.kb")
    broken_copy({f"kitchen/{rel}": ROOT / rel for rel in kitchen}, kbs, "kitchen/kb/examples/kitchen.kb", KITCHEN_BUG)
    mw = {f"kb/metaworld/{p.name}": p for p in (ROOT / "kb/metaworld").glob("*.kb")}
    mw["domains/metaworld/contract.kb"] = ROOT / "domains/metaworld/contract.kb"
    broken_copy(mw, kbs / "mw", "kb/metaworld/tasks.kb", METAWORLD_BUG)
    k_dir, m_dir = out / "kitchen", out / "metaworld"
    kintsugi("run", "--domain", "kitchen", "--bank", f"seed:0-{kitchen_episodes - 1}", "--kb", str(kbs / "kitchen/kb/examples/kitchen.kb"), "--workers", "1", "--no-progress", "--out", str(k_dir))
    kintsugi("run", "--domain", "metaworld", "--bank", "pick-place-v3", "--split", "train", "--episodes", "1", "--kb", str(kbs / "mw/kb/metaworld/metaworld.kb"),
             "--workers", "1", "--no-progress", "--out", str(m_dir))
    run = out / "run"
    run.mkdir(exist_ok=True)
    episodes = [json.loads(l) for d in (k_dir, m_dir) for l in (d / "episodes.jsonl").read_text().splitlines()]
    mw_failed = (m_dir / "failed_traces.jsonl").read_text()
    if not mw_failed.strip():
        sys.exit("the broken MetaWorld KB solved its episode; this benchmark needs a failed one")
    (run / "episodes.jsonl").write_text("".join(json.dumps(e, sort_keys=True) + "\n" for e in episodes))
    (run / "failed_traces.jsonl").write_text((k_dir / "failed_traces.jsonl").read_text() + mw_failed)
    summary = summarize(episodes)
    summary.update(domain="kitchen+metaworld", bank=f"kitchen seed:0-{kitchen_episodes - 1} + metaworld pick-place-v3 train seed 0",
                   kb=str(kbs / "kitchen/kb/examples/kitchen.kb"), llm_calls=0)
    (run / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return run


def measure(report: Path, repeat: int, screenshot: Path | None) -> dict:
    from kintsugi.report.browser import chromium

    loads, readies = [], []
    with chromium(width=1200, height=900) as b:
        for _ in range(repeat):
            b.page.goto("about:blank")
            readies.append(b.open(report) * 1000)
            loads.append(b.load_timing()["load"])
        mw = b.page.locator("details.episode", has_text="pick-place-v3").first
        t0 = time.perf_counter()
        mw.locator("summary").first.click()
        steps = mw.locator("details.step")
        n = steps.count()
        steps.nth(n - 1).locator("summary").first.click()
        b.page.wait_for_selector("details.episode[open] details.step[open] ul.tree", timeout=30_000)
        expand_ms = (time.perf_counter() - t0) * 1000
        if b.blocked or b.console_errors:
            sys.exit(f"the report loaded {b.blocked} / logged {b.console_errors}")
    return {
        "report_mb": round(report.stat().st_size / 1e6, 2),
        "load_ms": {"min": round(min(loads)), "median": round(statistics.median(loads)), "max": round(max(loads))},
        "ready_ms": {"min": round(min(readies)), "median": round(statistics.median(readies)), "max": round(max(readies))},
        "metaworld_steps": n,
        "expand_metaworld_episode_and_last_step_ms": round(expand_ms),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="runs/report-bench")
    ap.add_argument("--kitchen-episodes", type=int, default=199)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--reuse", action="store_true", help="reuse the run folder of an earlier call")
    args = ap.parse_args()
    out = Path(args.out)
    run = out / "run"
    if not (args.reuse and (run / "summary.json").is_file()):
        out.mkdir(parents=True, exist_ok=True)
        run = make_run(out, args.kitchen_episodes)
    t0 = time.perf_counter()
    kintsugi("report", str(run), "-o", str(out / "report.html"))
    build_s = time.perf_counter() - t0
    summary = json.loads((run / "summary.json").read_text())
    failed = len((run / "failed_traces.jsonl").read_text().splitlines())
    result = {"episodes": summary["total"], "failed_episodes": failed, "report_build_s": round(build_s, 2), **measure(out / "report.html", args.repeat, None)}
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
