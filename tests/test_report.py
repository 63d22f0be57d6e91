"""`kintsugi report` and `solve --format html`: what the page holds (the browser test checks what it shows)."""

import json
import re
from pathlib import Path

import pytest

from kintsugi.cli import main
from kintsugi.report import ReportError, load_run, run_html
from kintsugi.report.page import _data_script

from report_runs import BROKEN_GUARD, ROOT, evolve_run, kitchen_run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("report")
    return {"run": kitchen_run(base / "k"), "evolve": evolve_run(base)}


def blocks(html: str) -> dict:
    return {m.group(1): json.loads(m.group(2)) for m in re.finditer(r'<script type="application/json" id="([\w-]+)">(.*?)</script>', html, re.S)}


def test_run_report_holds_summary_failed_steps_and_sources(runs):
    html = run_html(runs["run"])
    summary = json.loads((runs["run"] / "summary.json").read_text())
    assert f"{summary['solved']}/{summary['total']}" in html and 'id="families"' in html
    assert "<td class=mono>heat</td><td class=num>0</td>" in html  # the broken family
    data = blocks(html)
    failed = [json.loads(l) for l in (runs["run"] / "failed_traces.jsonl").read_text().splitlines()]
    assert failed and data["kintsugi-data"]["episodes"] == len(failed)
    sources = {e[0]: e for e in data["kb-sources-data"]}
    assert BROKEN_GUARD.split(",")[0] in sources["L4.rule.HeatHere"][3] or "visited" in sources["L4.rule.HeatHere"][3]
    for i, ep in enumerate(failed):
        view = data[f"episode-data-{i}"]
        assert view["id"] == ep["episode_id"] and len(view["steps"]) == len(ep["steps"])
        # every proof node survives the interning, and names an entry whose source is in the page
        for step, orig in zip(view["steps"], ep["steps"]):
            if orig.get("trace") is None:
                continue
            nodes = view["nodes"]

            def rebuild(i):
                atom, key, kind, where, kids = nodes[i]
                d = {"atom": atom, "key": key, "kind": kind}
                if where:
                    d["where"] = where
                if kids:
                    d["children"] = [rebuild(k) for k in kids]
                return d

            assert rebuild(step["trace"]) == orig["trace"]
            for atom, key, kind, where, kids in nodes:
                assert key in sources or key == "L0.field.did", key
        assert [view["facts"][i] for i in view["steps"][0]["state"]["facts"]] == [
            (f[0] + "(" + ",".join(str(x) for x in f[1:]) + ")") if len(f) > 1 else f[0] for f in ep["steps"][0]["state"]["facts"]
        ]
        assert view["steps"][0].get("observation", "").startswith("Your task")
        assert any(s.get("why_not") for s in view["steps"])


def test_report_is_deterministic(runs):
    assert run_html(runs["run"]) == run_html(runs["run"])
    assert run_html(runs["evolve"]) == run_html(runs["evolve"])


def test_report_loads_nothing_from_the_network(runs):
    for html in (run_html(runs["run"]), run_html(runs["evolve"])):
        assert "Content-Security-Policy" in html and "default-src 'none'" in html
        refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"'#][^"']*)""", html) + re.findall(r"url\(|@import", html)
        assert refs == [], refs
        assert not re.search(r"https?://(?!www\.w3\.org/2000/svg)", html)


def test_evolve_report_has_curve_and_every_proposal(runs):
    run = load_run(runs["evolve"])
    html = run_html(runs["evolve"])
    assert run.proposals and 'id="curve"' in html and "<polyline" in html
    assert run.curve[0][0] == 0 and run.curve[-1][0] == sum(p.decision == "kept" for p in run.proposals)
    classes = {p.klass for p in run.proposals}
    assert {"accepted", "apply_failed", "verifier_rejected"} <= classes
    for p in run.proposals:
        assert f'id="proposal-{p.id}"' in html
        if p.decision != "apply_failed":
            assert p.unified.startswith("---") and p.before and p.after
    assert html.count('class="metrics"') == sum(p.before is not None for p in run.proposals)
    assert "focus <span class=muted>smoke</span>" in html and "protect <span class=muted>seed:6-11</span>" in html


def test_cli_report_writes_file_and_refuses_missing_folder(runs, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", str(runs["run"]), "-o", str(out)]) == 0
    assert out.read_text().startswith("<!DOCTYPE html>")
    assert main(["report", str(tmp_path / "nope")]) == 64
    assert "does not exist" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ReportError, match="holds no run records"):
        load_run(empty)
    (empty / "failed_traces.jsonl").write_text("{not json\n")
    with pytest.raises(ReportError, match=r"failed_traces.jsonl:1:"):
        load_run(empty)


def test_solve_format_html(capsys):
    assert main(["solve", str(ROOT / "kb/examples/kitchen.kb"), "--state", str(ROOT / "kb/examples/states/deposit.json"), "--why-not", "--format", "html"]) == 0
    html = capsys.readouterr().out
    d = blocks(html)["kintsugi-data"]["decision"]
    assert d["action"] == "put(mug_1,fridge_1)" and d["rule_key"] == "L4.rule.DepositAtGoal"
    assert d["nodes"][d["trace"]][0] == "put(mug_1,fridge_1)" and 'id="decision"' in html


def test_script_data_cannot_close_its_element():
    text = _data_script({"feedback": "</script><script>alert(1)</script> <!-- x"})
    body = text[text.index(">") + 1 : text.rindex("</script>")]
    assert "</" not in body and "<!--" not in body
    assert json.loads(body) == {"feedback": "</script><script>alert(1)</script> <!-- x"}
