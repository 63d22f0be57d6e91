"""docs/TESTING.md's worked example runs as written: the shipped kitchen KB passes, the
deliberately broken one fails with the shrunk counterexample the document shows."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "TESTING.md"


def example_blocks() -> list[str]:
    text = DOC.read_text(encoding="utf-8")
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_worked_example_passes_on_the_kb_and_fails_on_the_broken_one(tmp_path):
    block = next(b for b in example_blocks() if b.startswith("# tests/test_kitchen_never.py"))
    test_file = tmp_path / "test_kitchen_never.py"
    test_file.write_text(block, encoding="utf-8")
    env = dict(os.environ, PYTHONHASHSEED="0")
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", str(test_file), "-q", "-rA", "-p", "no:cacheprovider", "--rootdir", str(ROOT)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    assert re.search(r"PASSED .*test_never_puts_elsewhere", out), out
    assert re.search(r"FAILED .*test_broken_kb_puts_elsewhere", out), out
    assert "puts_elsewhere holds for this state" in out, out
    # hypothesis shrinks what it finds to a small state (which one can differ between its
    # versions), and the state the document shows is itself a counterexample
    found = json.loads(re.search(r"E\s+state: (\{.*\})\n", out).group(1))
    assert len(found["facts"]) + len(found["prev"]) <= 4, out
    shown = json.loads(re.search(r"E           state: (\{.*\})\n", DOC.read_text(encoding="utf-8")).group(1))
    assert len(shown["facts"]) + len(shown["prev"]) == 4
    ns: dict = {}
    exec(compile(block.replace('@pytest.mark.kintsugi_kb("kb/examples/kitchen.kb")', ""), str(DOC), "exec"), ns)
    from kintsugi.edits import KBDiff, apply
    from kintsugi.engine import Engine
    from kintsugi.gate import load_kb
    from kintsugi.states import parse_json_state

    broken, _ = apply(load_kb(ROOT / "kb/examples/kitchen.kb"), KBDiff(
        op="modify_rule_guard", layer="L4", key="L4.rule.DepositAtGoal", path="guard", payload="ready(O), rtype_of(D, _), at(D)"))
    for state in (found, shown):
        st = parse_json_state(json.dumps(state))
        assert ns["puts_elsewhere"](st, Engine(broken).decide(st)), state
        assert not ns["puts_elsewhere"](st, Engine.from_file(ROOT / "kb/examples/kitchen.kb").decide(st)), state


def test_other_snippets_run(tmp_path):
    blocks = [b for b in example_blocks() if not b.startswith("# tests/")]
    assert len(blocks) >= 2
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        for block in blocks:
            ns: dict = {}
            exec(compile(block, str(DOC), "exec"), ns)
            for name, fn in list(ns.items()):
                if name.startswith("test_") and callable(fn):
                    fn()
    finally:
        os.chdir(cwd)
