"""Names a new KB author gets wrong: reserved words, case rules, misspelt actions and thresholds."""

import pytest

from kintsugi.checker import check
from kintsugi.errors import KBError
from kintsugi.syntax import kb_from_text

BASE = 'raw at(int).\nprimitive p(str).\nskill READ = p("x").\noperator heat_on skill READ.\nthreshold patience = 6 in [1, 9].\n'


def _error(text: str) -> str:
    with pytest.raises(KBError) as e:
        check(kb_from_text(text, "t.kb"))
    return e.value.render()


@pytest.mark.parametrize(
    "src, suggestion",
    [
        ("raw target(int).", "'target' is a reserved word; rename it, e.g. goal or target_obj"),
        ("raw type(int).", "'type' is a reserved word; rename it, e.g. kind or obj_type"),
        ("type t.\nobject object : t.", "'object' is a reserved word; rename it, e.g. item or obj"),
        ("type t.\nobject step : t.", "'step' is a reserved word; rename it, e.g. phase or stage"),
        ("raw done.", "'done' is a reserved word; rename it, e.g. finished or is_done"),
        ("raw source(int).", "'source' is a reserved word; rename it, e.g. origin or from_place"),
        ("raw at(int).\npred p(int) { p(X) :- at(X), X = done. }", "constant name 'done' is a reserved word; rename it"),
        ("raw at(int).\nrule R priority 1 when at(X) do target.", "action name 'target' is a reserved word; rename it, e.g. goal"),
        ("raw at(int).\npred p { p :- at(step). }", "'step' is a reserved word; rename it, e.g. phase"),
    ],
)
def test_reserved_words_come_with_a_suggested_name(src, suggestion):
    assert suggestion in _error(src)


def test_uppercase_skill_in_do_explains_the_case_rule():
    msg = _error(BASE + "rule R priority 1 when at(_) do READ.")
    assert "an uppercase skill is reached through an operator: `operator read skill READ.` then `do read`" in msg
    msg = _error(BASE + "rule R priority 1 when at(_) do read.")
    assert "READ is a skill; an action names an operator: declare `operator read skill READ.`" in msg


def test_did_you_mean_for_actions_and_thresholds():
    assert "did you mean heat_on?" in _error(BASE + "rule R priority 1 when at(_) do heat_onn.")
    msg = _error(BASE + "rule R priority 1 when at(N), N >= patiense do heat_on.")
    assert "constant patiense where an int is expected" in msg and "did you mean patience?" in msg


def test_lowercase_skills_and_zero_argument_forms_are_valid():
    text = BASE + 'skill read = p("y").\nrule A priority 2 when true do read.\nrule B priority 1 do heat_on.\n'
    checked = check(kb_from_text(text, "t.kb"))
    assert set(checked.rules) == {"A", "B"}


def test_the_forms_dsl_md_documents_for_zero_arguments_doc_strings_and_no_when():
    text = (
        'raw heater_is_on "the heater\'s relay is closed".\n'
        "primitive read.\n"
        'type mode "how the thermostat runs".\n'
        "skill READ = read().\n"
        "operator refresh skill READ.\n"
        "rule Idle priority 1 when true do refresh.\n"
        "rule Fallback priority 0 do refresh.\n"
    )
    checked = check(kb_from_text(text, "t.kb"))
    assert checked.rules["Fallback"].guard == () or all(type(g).__name__ == "TrueLit" for g in checked.rules["Fallback"].guard)
    from kintsugi.engine import Engine, State

    d = Engine(checked).decide(State.of([("heater_is_on",)]))
    assert d.rule == "Idle" and d.calls[0].name == "read" and d.calls[0].args == ()
