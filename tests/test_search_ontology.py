"""L2 ontology candidates (kintsugi.harness.search.ontology): a constant the failure states
show and no L2 fact mentions gets the L2 facts of a known constant of the same type."""

from __future__ import annotations

from pathlib import Path

from kintsugi.checker import check
from kintsugi.edits import apply, parse_diff
from kintsugi.engine import Engine, State
from kintsugi.gate import load_kb
from kintsugi.harness.evidence import FailurePoint
from kintsugi.harness.search import ontology
from kintsugi.harness.search.candidates import Site, generate
from kintsugi.harness.search.quick import outcome

ROOT = Path(__file__).resolve().parents[1]


def _facts(cooler: str) -> list[tuple]:
    """A cool task, the apple in hand, the room shows a countertop and a cooler named ``cooler``."""
    return [("task_text", "cool some apple and put it in countertop."), ("task_cool", "apple", "countertop"),
            ("obs_at", "countertop_1"), ("obs_holding", "apple_1"), ("obj_type", "apple_1", "apple"),
            ("obj_type", "countertop_1", "countertop"), ("obj_type", f"{cooler}_1", cooler), ("obs_recep", "countertop_1"),
            ("obs_recep", f"{cooler}_1"), ("adm_go", f"{cooler}_1"), ("adm_put", "apple_1", "countertop_1")]


def _site(kb, engine, facts):
    st = State.of(facts, ())
    d = engine.decide(st, why_not=True)
    return st, Site(FailurePoint("e", "pick_cool_then_place_in_recep", 0, "last", "action", d.rule_key, d.action, tuple(facts), ()), d)


def test_an_unknown_type_gets_the_facts_of_a_known_one():
    kb = load_kb(ROOT / "kb" / "alfworld" / "alfworld.kb")
    engine = Engine(check(kb))
    assert outcome(engine, State.of(_facts("fridge"), ()))[:2] == ("action", "goto(fridge_1)")
    st, site = _site(kb, engine, _facts("icebox"))  # a word no L2 fact mentions
    assert outcome(engine, st)[:2] == ("none", None)
    cands = [c for c in generate(kb, [site]) if c.kind == "l2_mirror"]
    assert cands and len(cands) <= ontology.MAX_CANDIDATES and all(c.rank == ontology.RANK for c in cands)
    assert {c.note[0] for c in cands} == {"icebox"}  # apple and countertop are known: nothing for them
    assert all(c.note[1] not in ("apple", "countertop") for c in cands)  # a shown constant is no donor
    # receptacle types stand in for a receptacle type: the countertop's role; fridge among the first donors
    donors = list(dict.fromkeys(c.note[1] for c in cands))
    assert "fridge" in donors[:2]
    by_payload = {c.diff["payload"]: c for c in cands}
    cools = by_payload["cools(icebox)."]
    assert cools.diff["op"] == "add_object_fact" and cools.diff["key"] == "L2.affordance.cools"
    new, _audit = apply(kb, parse_diff(cools.diff))
    assert outcome(Engine(check(new)), st)[:2] == ("action", "goto(icebox_1)")  # the fridge's decision, renamed
    assert [c.diff for c in generate(kb, [site]) if c.kind == "l2_mirror"] == [c.diff for c in cands]  # deterministic


def test_no_candidate_when_the_ontology_knows_every_constant():
    kb = load_kb(ROOT / "kb" / "alfworld" / "alfworld.kb")
    engine = Engine(check(kb))
    _st, site = _site(kb, engine, _facts("fridge"))
    assert ontology.mirror_candidates(kb, [site]) == []
