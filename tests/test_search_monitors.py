"""The search editor edits monitors as it edits rules: a monitor's trigger literals are dropped,
added and its comparisons inverted (``modify_rule_guard`` on an L5 monitor), and its priority moved."""

import json
from pathlib import Path

from kintsugi.checker import check
from kintsugi.edits import apply, parse_diff
from kintsugi.engine import Engine, State
from kintsugi.gate import load_kb
from kintsugi.harness.evidence import FailurePoint
from kintsugi.harness.search.candidates import Site, generate

ROOT = Path(__file__).resolve().parents[1]


def _site(kb, facts, prev):
    st = State.of(facts, prev)
    d = Engine(check(kb)).decide(st, why_not=True)
    point = FailurePoint("e", "f", 0, "last", d.status, d.rule_key, d.action, tuple(tuple(f) for f in facts), tuple(tuple(p) for p in prev))
    return st, Site(point, d)


def test_a_blocked_monitor_gets_trigger_edits_that_apply():
    kb = load_kb(ROOT / "kb" / "examples" / "kitchen.kb")
    prev = json.loads((ROOT / "kb" / "examples" / "states" / "closed_cabinet.json").read_text())["prev"]
    st, site = _site(kb, [["nothing_happens"]], prev)
    assert site.decision.rule_key == "L4.rule.SearchPrior"  # both monitors were blocked above it
    cands = [c for c in generate(kb, [site]) if c.diff["key"].startswith("L5.monitor.")]
    payloads = {(c.diff["key"], c.diff["payload"]) for c in cands if c.kind == "guard_drop"}
    # bad_command is blocked by at(R) (the agent is not at a receptacle): dropping it comes first
    assert ("L5.monitor.bad_command", "nothing_happens, closed_seen(R), not is_open(R)") in payloads
    assert ("L5.monitor.stuck", "stall(N)") in payloads
    assert min(c.rank for c in cands if c.kind in ("guard_drop", "cmp_invert")) == 2  # after the rules' own edits
    inv = [c for c in cands if c.kind == "cmp_invert" and c.diff["key"] == "L5.monitor.stuck"]
    assert [c.diff["payload"] for c in inv] == ["stall(N), N < patience", "stall(N), N <= patience"]
    new, _ = apply(kb, parse_diff(inv[0].diff))
    assert [l.dsl() for l in new.get("L5.monitor.stuck").trigger] == ["stall(N)", "N < patience"]
    Engine(check(new)).decide(st)


def test_a_monitor_that_fired_gets_literal_additions_and_priority_moves():
    """A monitor whose trigger lost a literal fires where it should not: it is the site's winner,
    so literals are added to its trigger and its priority is moved below the rules that also held."""
    kb = load_kb(ROOT / "kb" / "examples" / "kitchen.kb")
    drop = {"op": "modify_rule_guard", "layer": "L5", "key": "L5.monitor.stuck", "path": "guard", "payload": "stall(N)"}
    faulty, _ = apply(kb, parse_diff(drop))
    prev = json.loads((ROOT / "kb" / "examples" / "states" / "closed_cabinet.json").read_text())["prev"]
    st, site = _site(faulty, [["arrived", "counter_1"]], prev)
    assert site.decision.rule_key == "L5.monitor.stuck"  # stall 1 now triggers it
    cands = generate(faulty, [site])
    adds = [c for c in cands if c.kind == "guard_add" and c.diff["key"] == "L5.monitor.stuck"]
    assert adds and all(c.diff["payload"].startswith("stall(N), ") for c in adds)
    new, _ = apply(faulty, parse_diff(adds[0].diff))
    Engine(check(new)).decide(st)
    moves = [c for c in cands if c.kind == "priority" and c.diff["key"] == "L5.monitor.stuck"]
    assert moves, "the monitor's priority is moved below a rule that also held"
    new, _ = apply(faulty, parse_diff(moves[0].diff))
    assert new.get("L5.monitor.stuck").priority == moves[0].diff["payload"]["priority"]
