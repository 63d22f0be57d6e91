"""The HTML report as a user sees it: headless Chromium (Debian's `chromium`) through Playwright.

Skipped only when no Chromium binary is installed (`.ci/run` installs it). Every request
that is not `file:` fails the test: the report must load nothing from the network."""

import json
import re
import time

import pytest

from kintsugi.report import run_html, write_html
from kintsugi.report.browser import chromium, find_chromium

from report_runs import evolve_run, kitchen_run

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(find_chromium() is None, reason="no Chromium installed (apt-get install chromium)"),
]


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    base = tmp_path_factory.mktemp("browser")
    run, evolve = kitchen_run(base / "k"), evolve_run(base)
    return {
        "run": write_html(base / "run.html", run_html(run)),
        "evolve": write_html(base / "evolve.html", run_html(evolve)),
        "failed": [json.loads(l) for l in (run / "failed_traces.jsonl").read_text().splitlines()],
    }


@pytest.fixture(scope="module")
def browser():
    with chromium(width=1200, height=900) as b:
        yield b
        assert b.blocked == [], f"the report tried to load {b.blocked}"
        assert b.console_errors == [], b.console_errors


@pytest.fixture(autouse=True)
def no_network_no_errors(request):
    yield
    if "browser" in request.fixturenames:
        b = request.getfixturevalue("browser")
        assert b.blocked == [], f"the report tried to load {b.blocked}"
        assert b.console_errors == [], b.console_errors


def test_the_network_guard_catches_requests(tmp_path, browser):
    """The guard the other tests rely on: a page that loads from the network is caught."""
    page = tmp_path / "leaky.html"
    page.write_text('<html><body data-ready="1"><img src="http://example.invalid/x.png"></body></html>', encoding="utf-8")
    browser.open(page)
    browser.page.wait_for_timeout(200)
    assert browser.blocked == ["http://example.invalid/x.png"]
    browser.blocked.clear()
    browser.console_errors.clear()


def first_collapsed_node_with_children(trace, depth=0):
    """A node the page shows collapsed (depth >= 1) that has children: (its atom, its first child's atom)."""
    for c in trace.get("children", []):
        if depth >= 0 and c.get("children"):
            return c["atom"], c["children"][0]["atom"], c
        found = first_collapsed_node_with_children(c, depth + 1)
        if found:
            return found
    return None


def test_expand_episode_step_and_proof_node(reports, browser):
    page = browser.page
    browser.open(reports["run"])
    assert page.locator("#summary").is_visible()
    assert "Failed episodes (%d)" % len(reports["failed"]) in page.locator("#failed h2").inner_text()
    ep = reports["failed"][0]
    page.locator("details.episode").first.locator("summary").click()
    steps = page.locator("details.episode[open] details.step")
    steps.first.wait_for()  # rendered by the toggle handler, after the click
    assert steps.count() == len(ep["steps"])
    k = next(i for i, s in enumerate(ep["steps"]) if s.get("trace") and first_collapsed_node_with_children(s["trace"]))
    step = steps.nth(k)
    step.locator("summary").first.click()
    step.locator("ul.tree.root").wait_for()
    trace = ep["steps"][k]["trace"]
    body = step.inner_text()
    assert trace["atom"] in body and trace["key"] in body  # the root and its direct children are open
    assert ep["steps"][k]["observation"].split(".")[0] in body  # the observation text
    parent, child, node = first_collapsed_node_with_children(trace)
    node_el = step.locator(f'details.node[data-atom="{parent}"]').first
    child_row = node_el.locator(f'[data-atom="{child}"]')
    assert not node_el.evaluate("e => e.open") and child_row.count() == 0  # collapsed, not yet rendered
    node_el.locator("summary").first.click()
    child_row.first.wait_for()
    assert node_el.evaluate("e => e.open")
    assert child_row.first.is_visible() and child in node_el.inner_text()
    # the node's KB entry, highlighted, one click away
    node_el.locator("summary .key").first.click()
    src = node_el.locator(":scope > .src")
    src.wait_for()
    assert src.is_visible()
    name = node["key"].split(".")[-1]
    assert re.search(rf"\b{name}\b", src.inner_text()) and src.locator("pre.hl span.nf, pre.hl span.nt").count() > 0
    # and from there to the KB section
    node_el.locator("summary a.jump").first.click()
    entry = page.locator(f'[id="src-{node["key"]}"]')
    entry.wait_for()
    assert page.locator("#kb-sources").evaluate("e => e.open") and entry.is_visible()


def test_why_not_is_shown(reports, browser):
    page = browser.page
    browser.open(reports["run"])
    ep = reports["failed"][0]
    k = next(i for i, s in enumerate(ep["steps"]) if s.get("why_not"))
    page.locator("details.episode").first.locator("summary").click()
    step = page.locator("details.episode[open] details.step").nth(k)
    step.locator("summary").first.click()
    table = step.locator("table.why")
    table.wait_for()
    assert table.is_visible()
    first = ep["steps"][k]["why_not"][0]
    assert first["name"] in table.inner_text() and first["blocked_by"] in table.inner_text()


def test_evolve_report_curve_and_proposal_diff(reports, browser):
    page = browser.page
    browser.open(reports["evolve"])
    assert page.locator("svg#curve").is_visible() and page.locator("svg#curve circle").count() >= 2
    kept = page.locator("details.proposal", has=page.locator(".tag.kept")).first
    kept.locator("summary").click()
    kept.locator(".diff pre").wait_for()
    assert kept.locator(".diff pre").is_visible() and "+rule" in kept.locator(".diff pre").inner_text()
    assert "before" in kept.locator("table.metrics").inner_text()
    failed = page.locator("details.proposal", has=page.locator(".tag.apply_failed")).first
    failed.locator("summary").click()
    failed.locator(".muted", has_text="not evaluated").wait_for()
    assert "not evaluated" in failed.inner_text()


def test_opens_fast(reports, browser):
    times = []
    for _ in range(3):
        browser.open(reports["run"])
        times.append(browser.load_timing()["load"])
    assert min(times) < 1000, times


@pytest.mark.slow
def test_200_episode_report_with_a_failed_metaworld_episode_opens_under_a_second(tmp_path):
    """benchmarks/report/bench_report.py end to end (about 2 minutes: 200 rollouts, one of them MetaWorld)."""
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("metaworld")
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, str(root / "benchmarks/report/bench_report.py"), "--out", str(tmp_path), "--repeat", "3"],
                          capture_output=True, text=True, timeout=1800, cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout[proc.stdout.index("{"):])
    assert result["episodes"] == 200 and result["metaworld_steps"] == 500
    assert result["load_ms"]["min"] < 1000, result
