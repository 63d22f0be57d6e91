"""The Pygments lexer, `check --format gnu` and `fmt --check/--write` (editor and pre-commit use)."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from pygments.lexers import get_lexer_by_name, get_lexer_for_filename
from pygments.token import Comment, Error, Keyword, Name, Number, Operator, Punctuation, String, Text

from kintsugi.cli import main
from kintsugi.lexer import KintsugiLexer

ROOT = Path(__file__).resolve().parents[1]
KB_FILES = sorted(ROOT.glob("kb/**/*.kb")) + sorted(ROOT.glob("domains/**/*.kb"))


def test_lexer_is_registered():
    assert isinstance(get_lexer_by_name("kintsugi"), KintsugiLexer)
    assert isinstance(get_lexer_for_filename("kitchen.kb"), KintsugiLexer)


@pytest.mark.parametrize("path", KB_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_token_of_every_kb_has_a_class(path):
    if not path.is_file():
        pytest.skip(f"{path} went away since collection")
    for ttype, value in KintsugiLexer().get_tokens(path.read_text(encoding="utf-8")):
        assert ttype is not Error and not (ttype is Text and value.strip()), (ttype, value)


def test_kitchen_uses_every_class():
    text = "".join(p.read_text() for p in sorted((ROOT / "kb/examples").glob("kitchen*.kb")))
    toks = list(KintsugiLexer().get_tokens(text))
    got = {t for t, _ in toks}
    for want in (Comment.Single, Keyword.Declaration, Keyword, Keyword.Namespace, Keyword.Type, Operator.Word, Operator,
                 Name.Function, Name.Tag, Name.Variable, Name.Constant, Name.Decorator, String.Double, Number.Integer, Punctuation):
        assert want in got, want
    pairs = {(v, t) for t, v in toks}
    assert ("DepositAtGoal", Name.Function) in pairs  # a declared rule name
    assert ("GrabTarget", Name.Function) in pairs  # named by a task step and by `protect`
    assert ("patience", Name.Constant) in pairs and ("N", Name.Variable) in pairs
    assert ("recep", Keyword.Type) in pairs and ("at", Name.Tag) in pairs and (":-", Operator) in pairs


def test_pygmentize_colours_kitchen():
    exe = shutil.which("pygmentize")
    cmd = [exe] if exe else [sys.executable, "-m", "pygments"]
    out = subprocess.run(cmd + ["-l", "kintsugi", "-f", "html", str(ROOT / "kb/examples/kitchen.kb")], capture_output=True, text=True, check=True).stdout
    classes = set(re.findall(r'<span class="(\w+)"', out))
    assert {"c1", "kd", "k", "nf", "nt", "nv", "no", "s2", "mi", "o", "ow", "kt"} <= classes, classes
    term = subprocess.run(cmd + ["-l", "kintsugi", str(ROOT / "kb/examples/kitchen.kb")], capture_output=True, text=True, check=True).stdout
    assert "\x1b[" in term


# ------------------------------------------------------------------ check --format gnu

GNU = re.compile(r"^(?P<file>[^:\n]+):(?P<line>\d+):(?P<col>\d+): (?P<sev>error|warning|note): (?P<msg>.+) \[(?P<code>[a-z-]+)\]$")


def test_check_gnu_lines(tmp_path, capsys):
    bad = tmp_path / "bad.kb"
    bad.write_text(
        'type t.\nraw r(t).\nprimitive cmd(str).\nskill go(X: t) = cmd("go {X}").\n'
        "rule A priority 1 when r(X), q(Y) do go(Z).\n",
        encoding="utf-8",
    )
    assert main(["check", "--format", "gnu", str(bad)]) == 2
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2, lines
    parsed = [GNU.match(l).groupdict() for l in lines]
    assert all(p["file"] == str(bad) and p["line"] == "5" and p["sev"] == "error" for p in parsed)
    assert {p["code"] for p in parsed} == {"undefined-predicate", "unsafe-variable"}
    assert parsed[0]["col"] == "30" and "q/1" in parsed[0]["msg"]


def test_check_gnu_syntax_error_and_clean_kb(tmp_path, capsys):
    bad = tmp_path / "broken.kb"
    bad.write_text("type t.\nrule A priority when do go.\n", encoding="utf-8")
    assert main(["check", "--format", "gnu", str(bad)]) == 2
    out = capsys.readouterr().out.strip()
    assert GNU.match(out) and out.startswith(f"{bad}:2:") and out.endswith("[syntax]")
    assert main(["check", "--format", "gnu", str(ROOT / "kb/examples/kitchen.kb")]) == 0
    assert capsys.readouterr().out == ""  # nothing to say about a clean KB


# ------------------------------------------------------------------ fmt for pre-commit

UGLY = "kb x.\ntype   t.\nraw r( t ).\n"


def test_fmt_check_and_write(tmp_path, capsys):
    good = tmp_path / "good.kb"
    shutil.copy(ROOT / "domains/kitchen/contract.kb", good)
    ugly = tmp_path / "ugly.kb"
    ugly.write_text(UGLY, encoding="utf-8")
    good_mtime = good.stat().st_mtime_ns
    assert main(["fmt", "--check", str(good), str(ugly)]) == 1
    err = capsys.readouterr().err
    assert f"would reformat {ugly}" in err and str(good) not in err
    assert ugly.read_text() == UGLY  # --check never writes
    assert main(["fmt", "--write", str(good), str(ugly)]) == 0
    assert f"reformatted {ugly}" in capsys.readouterr().err
    assert good.stat().st_mtime_ns == good_mtime  # untouched when already canonical
    assert main(["fmt", "--check", str(good), str(ugly)]) == 0  # idempotent
    assert not list(tmp_path.glob("*.tmp"))


def test_fmt_goes_on_past_a_broken_file(tmp_path, capsys):
    broken = tmp_path / "broken.kb"
    broken.write_text("rule A priority do .\n", encoding="utf-8")
    ugly = tmp_path / "ugly.kb"
    ugly.write_text(UGLY, encoding="utf-8")
    assert main(["fmt", "--check", str(broken), str(ugly), str(tmp_path / "missing.kb")]) == 2
    err = capsys.readouterr().err
    assert "broken.kb:1:" in err and f"would reformat {ugly}" in err and "cannot read" in err


def test_repository_kbs_are_formatted():
    files = [str(p) for p in sorted((ROOT / "kb/examples").glob("*.kb"))]
    assert main(["fmt", "--check", *files]) == 0


def test_pre_commit_hooks_name_real_commands():
    text = (ROOT / ".pre-commit-hooks.yaml").read_text()
    assert "entry: kintsugi fmt --write" in text and "entry: kintsugi fmt --check" in text and r"files: \.kb$" in text


@pytest.mark.parametrize("doc", ["docs/DSL.md", "docs/TESTING.md", "README.md"])
def test_kb_code_blocks_in_the_docs_lex_cleanly(doc):
    """The docs mark KB text as ```kintsugi (Sphinx/MkDocs highlight it with this lexer)."""
    import re as _re

    blocks = _re.findall(r"```kintsugi\n(.*?)```", (ROOT / doc).read_text(encoding="utf-8"), _re.S)
    if doc == "docs/DSL.md":
        assert len(blocks) >= 10
    for block in blocks:
        for ttype, value in KintsugiLexer().get_tokens(block):
            assert ttype is not Error and not (ttype is Text and value.strip()), (doc, ttype, value)
