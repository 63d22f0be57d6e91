"""Parsing, the canonical formatter and syntax diagnostics."""

from pathlib import Path

import pytest

from kintsugi import ir
from kintsugi.errors import KBSyntaxError
from kintsugi.syntax import format_module, grammar_text, load_modules, parse_text

ROOT = Path(__file__).resolve().parents[1]
KB_FILES = sorted(ROOT.glob("kb/**/*.kb"))


def test_grammar_ships_in_the_package():
    assert "rule_def" in grammar_text()


@pytest.mark.parametrize("path", KB_FILES, ids=[str(p.relative_to(ROOT)) for p in KB_FILES])
def test_every_kb_file_round_trips(path):
    text = path.read_text()
    module = parse_text(text, str(path))
    out = format_module(module)
    again = parse_text(out, "formatted")
    assert again.entries == module.entries
    assert again.includes == module.includes
    assert format_module(again) == out  # the format is a fixpoint


def test_kb_files_exist():
    assert any(p.name == "kitchen.kb" for p in KB_FILES)


def test_every_layer_keyword_parses():
    src = """kb all.
    source s "doc".
    raw r(int).
    primitive command(str).
    field f(int) { f(X) :- r(X). }
    ground g { g :- r(_). }
    target t(int) { t(X + 1) :- r(X). }
    pred p(int) { p(X) :- f(X), not g, X > 2. }
    threshold th = 3 in [1, 5].
    type thing < any "a thing".
    object a : thing.
    relation rel(thing) { rel(a). }
    affordance aff(thing) { aff(a). }
    skill S(X: int) = command("go {X}").
    operator op(X: int) pre p(X) eff f(X) skill S(X).
    rule R priority 5 when p(X) do op(X).
    monitor m when g recover R protect R.
    recovery Rec for m priority 3 when r(X) do op(X).
    @prov("ledger:1", 2)
    task tk(X: int) priority 7 when r(X)
      step one : R until f(X)
      step two : do op(X)
      done p(X).
    """
    m = parse_text(src, "all.kb")
    kinds = {e.kind for e in m.entries}
    assert kinds == set(ir.LAYER_OF_KIND)
    assert m.entries[-1].annotations[0].args == ("ledger:1", 2)
    assert {e.layer for e in m.entries} == {"S0", "L0", "L1", "L2", "L3", "L4", "L5", "L7"}


def diag(src: str):
    with pytest.raises(KBSyntaxError) as e:
        parse_text(src, "t.kb")
    return e.value.diagnostics


def test_missing_dot_is_named():
    d = diag("rule A priority 1 when p do q\nrule B priority 2 when p do q.")
    assert d[0].span.line == 2
    assert 'missing "."' in d[0].message


def test_several_syntax_errors_in_one_run():
    d = diag("rule A priority when p do q.\npred ok { ok. }\nrule B prio 2 do q.\n")
    assert [x.span.line for x in d] == [1, 3]


def test_reserved_word_as_name():
    d = diag("pred task(int) { task(1). }")
    assert "reserved" in d[0].message


def test_single_quotes_hint():
    d = diag("skill S = command('x').")
    assert "double quotes" in d[0].message


def test_rendered_error_has_caret():
    with pytest.raises(KBSyntaxError) as e:
        parse_text("pred p(int) {\n  p(X) :- q(X) r(X).\n}\n", "t.kb")
    text = e.value.render()
    assert "t.kb:2:" in text and "^" in text and "p(X) :- q(X) r(X)." in text


def test_includes_are_followed_once(tmp_path):
    (tmp_path / "a.kb").write_text('include "b.kb".\ninclude "c.kb".\nraw x.\n')
    (tmp_path / "b.kb").write_text('include "c.kb".\nraw y.\n')
    (tmp_path / "c.kb").write_text("raw z.\n")
    mods = load_modules(tmp_path / "a.kb")
    assert [e.name for m in mods for e in m.entries] == ["z", "y", "x"]


def test_missing_include_is_a_kb_error(tmp_path):
    (tmp_path / "a.kb").write_text('include "nope.kb".\n')
    with pytest.raises(KBSyntaxError) as e:
        load_modules(tmp_path / "a.kb")
    assert "cannot read" in e.value.render()


def test_formatter_keeps_comments_between_entries():
    src = "// about the KB\nkb k.\n\n// the raw fact\nraw r(int).\n/* block\n   comment */\nraw s.\n// the end\n"
    out = format_module(parse_text(src, "c.kb"))
    for line in ("// about the KB", "// the raw fact", "/* block", "   comment */", "// the end"):
        assert line in out
    assert out.index("// the raw fact") < out.index("raw r(int).") < out.index("/* block") < out.index("raw s.")
    assert format_module(parse_text(out, "c.kb")) == out
