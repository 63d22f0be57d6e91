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
    assert "Falsifying example" in out and "puts_elsewhere holds for this state" in out
    # the counterexample the document shows is the one hypothesis finds and shrinks to
    shown = re.search(r"E           (state: \{.*\})\n", DOC.read_text(encoding="utf-8")).group(1)
    assert shown in out, out
    state = json.loads(shown[len("state: "):])
    assert len(state["facts"]) + len(state["prev"]) == 4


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
