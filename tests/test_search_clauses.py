"""Clause edits of derived relations (harness/search/clauses.py): generated from the failure
site of a small KB, deterministic, capped, and found by the screen when they change the
decision there."""

from __future__ import annotations

from kintsugi.checker import check
from kintsugi.engine import Engine, State
from kintsugi.harness.evidence import FailurePoint
from kintsugi.harness.search import SearchEditor
from kintsugi.harness.search import clauses
from kintsugi.harness.search.candidates import Site, generate
from kintsugi.harness.search.quick import outcome
from kintsugi.syntax import kb_from_text

# one refusal marks an item gone for the rest of the episode: once every wanted item was
# refused, no rule fires
KB = """
kb tiny.
source tiny "a toy world".
type item "an item".
raw seen(item) "item I is on offer".
raw refused(item) "the last fetch of I was refused".
raw known(item) "I names a kind".
primitive command(str) "send a command".

field gone(item) {
  gone(I) :- refused(I).
  gone(I) :- prev gone(I).
}

pred want(item) {
  want(I) :- seen(I), not gone(I).
}

skill FETCH(I: item) = command("get {I}").
operator fetch(I: item) skill FETCH(I).

rule Fetch priority 50 when want(I) do fetch(I).
"""


def _site():
    kb = kb_from_text(KB, "tiny.kb")
    facts = (("seen", "a"),)
    prev = (("gone", "a"),)
    st = State.of(facts, prev)
    d = Engine(check(kb)).decide(st, why_not=True)
    assert d.status == "none"  # the carried-over refusal blocks the only rule
    point = FailurePoint("e", "t", 3, "last", d.status, d.rule_key, d.action, facts, prev)
    return kb, st, Site(point, d)


def test_clause_edits_are_generated_for_the_relations_the_site_depends_on():
    kb, _st, site = _site()
    cands = generate(kb, [site])
    edits = [c for c in cands if c.kind.startswith("clause")]
    notes = [c.diff["rationale"] for c in edits]
    # L0 first (the belief state), a literal added to the field's first clause, then the
    # carry-over clause dropped one rank later; the L1 predicate after
    assert edits[0].diff["key"] == "L0.field.gone" and edits[0].kind == "clause_belief"
    assert "search editor: add known(I) to clause 1 of gone" in notes
    assert "search editor: add not known(I) to clause 1 of gone" in notes
    carry = [c for c in edits if "carry-over" in c.diff["rationale"]]
    assert len(carry) == 1 and carry[0].rank == edits[0].rank + 1 == 1
    assert "gone(I) :- prev gone(I)" not in carry[0].diff["payload"]
    assert any(c.diff["key"] == "L1.pred.want" and "drop not gone(I)" in c.diff["rationale"] for c in edits)
    # no edit adds a predicate that depends on the relation edited (want reads gone), the
    # relation itself, or a literal that is already there
    assert not any("add want" in n or "add not want" in n or "add gone" in n for n in notes)
    assert not any("add refused(I) to clause 1 of gone" in n for n in notes)
    # gone holds where no rule fires and `want` reads it under `not`: its edits rank 0 (the
    # carry-over drop 1); the L1 predicate's edits come late (rank LATE)
    assert {c.rank for c in edits if c.diff["key"] == "L0.field.gone"} == {0, 1}
    assert {(c.rank, c.kind) for c in edits if c.diff["key"] == "L1.pred.want"} == {(clauses.LATE, "clause")}


def test_clause_edits_come_late_when_a_rule_fires():
    kb = kb_from_text(KB, "tiny.kb")
    facts = (("seen", "a"), ("seen", "b"))
    prev = (("gone", "a"),)
    st = State.of(facts, prev)
    d = Engine(check(kb)).decide(st, why_not=True)
    assert d.status == "action" and d.action == "fetch(b)"
    point = FailurePoint("e", "t", 3, "last", d.status, d.rule_key, d.action, facts, prev)
    edits = [c for c in generate(kb, [Site(point, d)]) if c.kind.startswith("clause")]
    assert edits and {c.rank for c in edits} <= {clauses.LATE, clauses.LATE + 1} and {c.kind for c in edits} == {"clause"}


def test_clause_edits_are_deterministic_and_capped(monkeypatch):
    kb, _st, site = _site()
    first = [c.digest() for c in generate(kb, [site])]
    assert first == [c.digest() for c in generate(kb, [site])]
    monkeypatch.setattr(clauses, "MAX_CLAUSE_EDITS", 2)
    assert sum(c.kind.startswith("clause") for c in generate(kb, [site])) == 2


def test_the_screen_passes_a_clause_edit_that_unblocks_the_site():
    kb, st, site = _site()
    base = Engine(check(kb))
    before = [outcome(base, st)]
    ed = SearchEditor(0)
    by_note = {c.diff["rationale"]: c for c in generate(kb, [site]) if c.kind.startswith("clause")}
    # the refusal of `a` is no longer remembered: `a` is fetched again
    assert ed.prescreen(kb, by_note["search editor: drop the carry-over clause gone(I) :- prev gone(I). of gone"], [st], before) == [0]
    # known(a) does not hold: with it added, gone(a) is not derived from the refusal, but the
    # carried-over fact still holds at this state, so nothing changes
    assert ed.prescreen(kb, by_note["search editor: add known(I) to clause 1 of gone"], [st], before) == []
