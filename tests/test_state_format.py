"""docs/STATE.md's examples, run: every `<!-- run: ... -->` command must print exactly the
block that follows it (stdout, or stderr for an error example), with the exit code shown.

Regenerate the blocks after a deliberate output change with
``python tests/test_state_format.py --write`` and review the diff."""

import io
import re
import shlex
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "STATE.md"
MARK = re.compile(r"<!-- (file|run): (.+?) -->\n```([a-z]*)\n(.*?)```\n", re.S)
RUN = re.compile(r"^(?P<cmd>.+?)(?: < (?P<stdin>\S+))?(?: \(exit (?P<code>\d+)\))?$")


def examples(text: str):
    return [(m.group(1), m.group(2), m.group(4), m.span(4)) for m in MARK.finditer(text)]


def run(cmd: str, files: dict, tmp: Path, monkeypatch, capsys) -> tuple[int, str, str]:
    from kintsugi.cli import main

    m = RUN.match(cmd)
    assert m, cmd
    argv = shlex.split(m.group("cmd"))
    assert argv[0] == "kintsugi"
    for name, body in files.items():
        (tmp / name).write_text(body, encoding="utf-8")
    data = tmp / "tests" / "data"
    if not data.exists():
        data.parent.mkdir(parents=True, exist_ok=True)
        data.symlink_to(ROOT / "tests" / "data")
    monkeypatch.chdir(tmp)
    if m.group("stdin"):
        monkeypatch.setattr(sys, "stdin", io.StringIO(files[m.group("stdin")]))
    capsys.readouterr()
    code = main(argv[1:])
    out, err = capsys.readouterr()
    return code, out, err, int(m.group("code") or 0)


def _cases():
    text = DOC.read_text(encoding="utf-8")
    files: dict = {}
    out = []
    for kind, arg, body, _span in examples(text):
        if kind == "file":
            files[arg] = body
        else:
            out.append(pytest.param(arg, body, dict(files), id=arg.replace("kintsugi solve tests/data/thermostat.kb ", "")))
    return out


def test_the_doc_has_examples():
    kinds = [k for k, *_ in examples(DOC.read_text(encoding="utf-8"))]
    assert kinds.count("file") >= 6 and kinds.count("run") >= 10


@pytest.mark.parametrize("cmd, expected, files", _cases())
def test_state_doc_example(cmd, expected, files, tmp_path, monkeypatch, capsys):
    code, out, err, want = run(cmd, files, tmp_path, monkeypatch, capsys)
    assert code == want, (out, err)
    shown = out if want == 0 else err
    assert shown == expected, f"docs/STATE.md example `{cmd}` prints:\n{shown}"


if __name__ == "__main__":  # pragma: no cover - maintainer helper: fill the blocks from the current output
    import contextlib
    import os
    import tempfile

    from kintsugi.cli import main

    text = DOC.read_text(encoding="utf-8")
    files: dict = {}
    pieces, last = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        os.symlink(ROOT / "tests", Path(tmp) / "tests")
        for kind, arg, body, (a, b) in examples(text):
            if kind == "file":
                files[arg] = body
                (Path(tmp) / arg).write_text(body, encoding="utf-8")
                continue
            m = RUN.match(arg)
            argv = shlex.split(m.group("cmd"))[1:]
            o, e = io.StringIO(), io.StringIO()
            cwd = os.getcwd()
            os.chdir(tmp)
            old_in = sys.stdin
            if m.group("stdin"):
                sys.stdin = io.StringIO(files[m.group("stdin")])
            try:
                with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
                    code = main(argv)
            finally:
                sys.stdin = old_in
                os.chdir(cwd)
            print(f"{arg}: exit {code}", file=sys.stderr)
            pieces.append(text[last:a])
            pieces.append(o.getvalue() if not m.group("code") else e.getvalue())
            last = b
    pieces.append(text[last:])
    if "--write" in sys.argv:
        DOC.write_text("".join(pieces), encoding="utf-8")
    else:
        sys.stdout.write("".join(pieces))


# ------------------------------------------------------------------ the format, unit by unit

from kintsugi.engine import Engine, State, load_state, parse_asp_state  # noqa: E402
from kintsugi.errors import StateError  # noqa: E402
from kintsugi.states import check_constants, next_state, parse_json_state  # noqa: E402


def test_zero_argument_and_compound_facts_read_alike_in_json_and_asp():
    j = parse_json_state('{"facts": [["heater_is_on"], ["temp", 3]], "prev": [["did", ["go", "kitchen"]], ["did", "heat_on"]]}')
    a = parse_asp_state("heater_is_on. temp(3).\nprev(did(go(kitchen))). prev(did(heat_on)).")
    assert j == a
    assert ("heater_is_on",) in j.facts and ("did", ("go", "kitchen")) in j.prev


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"facts": ["heater_is_on"]}', 'write ["heater_is_on"] for a fact with no arguments'),
        ('{"facts": [["temp", 1.5]]}', "is not a fact argument"),
        ('{"facts": [["temp", true]]}', "is not a fact argument"),
        ('{"facts": {"temp": 1}}', "is a list of [predicate, args...]"),
        ('[["temp", 1]]', "a JSON state is an object"),
        ('{"facts": [["temp", 1]],\n "prev": [["stall" 2]]}', "<state>:2:20: invalid JSON"),
    ],
)
def test_json_state_errors(text, message):
    with pytest.raises(StateError, match=re.escape(message)):
        parse_json_state(text)


@pytest.mark.parametrize(
    "text, message",
    [
        ("temp(1).\ntoo_cold :- temp(T).", "<state>:2:1: a state holds facts only"),
        ("temp(1).\n\ntemp(X).", "<state>:3:1: a state fact is ground"),
        ("temp(1).\n{ temp(2) }.", "<state>:2:1: a state holds plain facts only"),
        ("temp(1).\nsetpoint(2)\nmode(eco).", '<state>:3:1: not valid ASP facts: unexpected <IDENTIFIER> (is the "." at the end of line 2 missing?)'),
    ],
)
def test_asp_state_errors_have_line_numbers(text, message):
    with pytest.raises(StateError, match=re.escape(message)):
        parse_asp_state(text)


def test_constants_checked_against_declared_objects_only_where_declared():
    e = Engine.from_file(ROOT / "tests" / "data" / "thermostat.kb")
    check_constants(e.checked, State.of([("mode", "eco"), ("temp", 1)]))
    with pytest.raises(StateError, match=r"'ecco' is not a declared mode; the mode objects are comfort, eco \(did you mean: eco\?\)"):
        check_constants(e.checked, State.of([("mode", "ecco")]))
    # the example world's states (types whose objects come from observations) all pass
    k = Engine.from_file(ROOT / "kb" / "examples" / "kitchen.kb")
    for p in sorted((ROOT / "kb" / "examples" / "states").glob("*.json")):
        check_constants(k.checked, load_state(p))


def test_subtype_objects_count_for_their_parent_type():
    from kintsugi.syntax import kb_from_text

    kb = kb_from_text("type place.\ntype room < place.\nobject hall : room.\nraw at(place).\nprimitive p(str).\nskill S = p(\"x\").\noperator noop skill S.\nrule R priority 1 when at(_) do noop.\n", "t.kb")
    e = Engine(kb)
    check_constants(e.checked, State.of([("at", "hall")]))
    with pytest.raises(StateError, match="did you mean: hall"):
        check_constants(e.checked, State.of([("at", "hal")]))


def test_next_state_chains(tmp_path):
    e = Engine.from_file(ROOT / "tests" / "data" / "thermostat.kb")
    s0 = State.of([("temp", 17), ("setpoint", 21)])
    d0 = e.decide(s0)
    nxt = next_state(s0, d0)
    assert ["did", "heat_on"] in nxt["prev"] and nxt["decision"]["action"] == "heat_on"
    p = tmp_path / "next.json"
    p.write_text(json.dumps(nxt))
    s1 = load_state(p)
    assert s1.prev == State.of((), d0.fields).prev
    assert e.decide(s1).action == "heat_on"  # the heater is not on in these facts yet


import json  # noqa: E402
