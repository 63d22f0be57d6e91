"""docs/report.png: the report of a kitchen run with a deliberately broken KB, as Chromium shows
it after a user opens a failed episode, a step, a proof node and the KB entry behind it.

    python benchmarks/report/screenshot.py [--out docs/report.png]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))


def main() -> int:
    from report_runs import kitchen_run

    from kintsugi.report import run_html, write_html
    from kintsugi.report.browser import chromium

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs/report.png"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = kitchen_run(Path(tmp) / "k")
        html = write_html(Path(tmp) / "report.html", run_html(run))
        with chromium(width=1100, height=1000) as b:
            b.open(html)
            p = b.page
            p.locator("details.episode").first.locator("summary").click()
            step = p.locator("details.episode[open] details.step").nth(3)
            step.locator("summary").first.click()
            node = step.locator("details.node details.node").first
            node.locator("summary").first.click()
            node.locator("summary .key").first.click()
            node.locator("details.node").first.locator("summary").first.click()
            p.wait_for_timeout(100)
            # the page down to the expanded step (the steps after it are cut off)
            box = step.locator("ul.tree.root").bounding_box()
            scroll = p.evaluate("() => window.scrollY")
            p.screenshot(path=args.out, full_page=True, clip={"x": 0, "y": 0, "width": 1100, "height": scroll + box["y"] + box["height"] + 60})
            if b.blocked or b.console_errors:
                sys.exit(f"{b.blocked} {b.console_errors}")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
