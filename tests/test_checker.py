"""The checker reports every error at once, each with file:line:col, key and caret."""

import pytest

from kintsugi.checker import check
from kintsugi.errors import KBTypeError
from kintsugi.syntax import kb_from_text

HEADER = """
type place.
raw at(place).
raw n(int).
primitive command(str).
skill GO(P: place) = command("go {P}").
skill walk(P: place) = command("walk {P}").
operator go(P: place) pre at(P) skill GO(P).
"""


def errors(src: str):
    with pytest.raises(KBTypeError) as e:
        check(kb_from_text(HEADER + src, "t.kb"))
    return e.value


def codes(src: str):
    return [d.code for d in errors(src).diagnostics if d.severity == "error"]


def test_ok():
    c = check(kb_from_text(HEADER + "rule R priority 1 when at(P) do go(P).", "t.kb"))
    assert "R" in c.rules


@pytest.mark.parametrize(
    "src, code",
    [
        ("rule R priority 1 when nowhere(P) do go(P).", "undefined-predicate"),
        ("rule R priority 1 when at(P, P) do go(P).", "arity-mismatch"),
        ("rule R priority 1 when not at(P) do walk(P).", "unsafe-variable"),
        ("rule R priority 1 when at(P) do fly(P).", "unresolved-action"),
        ("rule R priority 1 when at(P) do go(P, P).", "action-arity"),
        ("rule R priority 1 when n(X) do go(X).", "type-mismatch"),
        ("threshold t = 60 in [5, 50].", "threshold-bounds"),
        ("rule R priority 1 when at(P) do go(P).\nrule R priority 2 when at(P) do go(P).", "duplicate-key"),
        ("task t(P: place) when at(P) step s : Nope done at(P).", "step-unresolved"),
        ("monitor m when at(P) recover Nope.", "monitor-incomplete"),
        ("pred p(place) { p(X) :- at(X), not q(X). }\npred q(place) { q(X) :- at(X), not p(X). }", "non-stratified"),
        ("skill S(X: int) = command(\"{Y}\").", "template-var"),
        ("skill S(X: int) = launch(X).", "unknown-primitive"),
        ("operator o(P: place) skill GO(P, P).", "skill-arity"),
        ("operator o(X: int) skill GO(X).", "skill-arg-type"),
        ("pred p(place) { q(X) :- at(X). }", "head-mismatch"),
        ("pred k_x(place) { k_x(X) :- at(X). }", "reserved-name"),
        ("rule R priority 1 when at(P) do go(P).\nrecovery Q for nomon priority 1 when at(P) do go(P).", "unknown-monitor"),
        ("pred p(int) { p(X) :- n(Y), X > Y. }", "unsafe-variable"),
        ("pred p(nosuch) { p(X) :- at(X). }", "unknown-type"),
    ],
)
def test_error_codes(src, code):
    assert code in codes(src)


def test_all_errors_in_one_run_with_positions_and_carets():
    e = errors("rule A priority 1 when nowhere(P) do go(P).\nrule B priority 1 when at(P) do fly(P).\nthreshold t = 0 in [1, 2].")
    errs = [d for d in e.diagnostics if d.severity == "error"]
    assert len(errs) >= 3
    text = e.render()
    for d in errs:
        assert d.span is not None and d.span.line > 0 and d.span.column > 0
        assert f"t.kb:{d.span.line}:{d.span.column}" in text
        assert d.key is not None and d.key.startswith(("L1.", "L4."))
    assert "^" in text
    assert "3 error(s)" in text


def test_suggestion_for_typo():
    e = errors("rule R priority 1 when att(P) do go(P).")
    assert any("did you mean at" in n for d in e.diagnostics for n in d.notes)


def test_unreachable_rule_is_a_warning():
    c = check(kb_from_text(HEADER + "pred empty(place).\nrule R priority 1 when empty(P) do go(P).", "t.kb"))
    assert [w.code for w in c.warnings] == ["unreachable"]


def test_counter_recursion_is_warned():
    c = check(kb_from_text(HEADER + "pred c(int) { c(0) :- n(_). c(N + 1) :- c(N). }", "t.kb"))
    assert "unbounded-recursion" in [w.code for w in c.warnings]


def test_bounded_arithmetic_recursion_is_fine():
    from kintsugi.engine import Engine, State

    kb = kb_from_text(HEADER + "pred c(int) { c(0) :- n(_). c(N + 1) :- c(N), N < 5. }\nrule R priority 1 when c(5), at(P) do go(P).", "t.kb")
    assert Engine(kb).decide(State.of([("n", 1), ("at", "a")])).action == "go(a)"


def test_stratified_recursion_is_fine():
    check(kb_from_text(HEADER + "raw door(place, place).\npred reach(place) { reach(P) :- at(P). reach(Q) :- reach(P), door(P, Q). }", "t.kb"))


def test_api_built_entries_get_the_same_checks():
    from kintsugi import ir

    kb = kb_from_text(HEADER, "t.kb")
    rule = ir.Rule("R", 1, (ir.AtomLit(ir.Atom("nowhere", (ir.Var("P"),))),), ir.Action("go", (ir.Var("P"),)))
    with pytest.raises(KBTypeError) as e:
        check(kb.replace_entries(kb.entries + (rule,)))
    assert "undefined-predicate" in [d.code for d in e.value.diagnostics]
    with pytest.raises(ValueError):
        ir.Rule("bad name", 1)
