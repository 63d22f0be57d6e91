"""The search editor: determinism, no peeking (logged file access), and the pre-screen."""

import io
import json
import sys
import threading
from pathlib import Path

import pytest

from kintsugi.gate import load_kb
from kintsugi.harness.editors import EditorError, make_editor
from kintsugi.harness.evidence import FailurePoint, failure_points
from kintsugi.verifier import Bank, Verifier
from kintsugi.harness.loop import evolve
from kintsugi.harness.search import SearchEditor
from kintsugi.harness.search.candidates import Candidate, pattern_values
from kintsugi.harness.search.quick import outcome
from kintsugi.engine import Engine, State
from kintsugi.checker import check
from kintsugi import ir
from kintsugi.syntax import format_kb

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT / "kb/examples/kitchen.kb"
FOCUS, PROTECT = "seed:0-5", "seed:6-11"


def mutated(tmp_path: Path, drop_key: str = "L4.rule.OpenHere") -> Path:
    """The kitchen KB without one rule, written where the editor's sandbox is not."""
    kb = load_kb(KITCHEN)
    bad = kb.replace_entries(tuple(e for e in kb.entries if e.key != drop_key))
    path = tmp_path / "faulty" / "kitchen_faulty.kb"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(format_kb(bad), encoding="utf-8")
    return path


def run(tmp_path, start, editor, name="run", rounds=1, **kw):
    return evolve("kitchen", start, editor, focus=FOCUS, protect=PROTECT, run_dir=tmp_path / name, rounds=rounds, smoke=1, out=io.StringIO(), **kw)


def test_make_editor_search_spec():
    ed = make_editor("search:seed=3,max_screen=50")
    assert isinstance(ed, SearchEditor) and ed.seed == 3 and ed.max_screen == 50
    assert make_editor("search").seed == 0
    assert make_editor("search").threshold_demotion == "kind"
    assert make_editor("search:threshold_demotion=key,key_penalty=2").threshold_demotion == "key"
    with pytest.raises(EditorError, match="seed=N"):
        make_editor("search:temperature=1")
    with pytest.raises(EditorError, match="integer"):
        make_editor("search:seed=x")
    with pytest.raises(EditorError, match="'kind' or 'key'"):
        make_editor("search:threshold_demotion=3")


OPENED: list[str] = []
#: the thread whose file opens are recorded (the editor's, while it proposes), else None
WATCH: dict = {"thread": None, "installed": False}


def _hook(event, args):
    # an audit hook stays for the rest of the process: it records only the watched thread's
    # opens (not a watchdog's or a library's background thread) and does nothing otherwise
    if event == "open" and WATCH["thread"] is not None and WATCH["thread"] == threading.get_ident() and args and isinstance(args[0], (str, Path)):
        OPENED.append(str(args[0]))


def _install_hook():
    """Audit hooks cannot be removed: install this one once per process."""
    if not WATCH["installed"]:
        sys.addaudithook(_hook)
        WATCH["installed"] = True


def small_editor(seed=0):
    return SearchEditor(seed, max_sites=8, quota=1, kind_screen=6)


def watched(ed):
    real = ed.propose

    def propose(rnd):
        WATCH["thread"] = threading.get_ident()
        try:
            return real(rnd)
        finally:
            WATCH["thread"] = None

    ed.propose = propose
    return ed


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two runs of the same seed on the same faulty KB, the file opens of the first watched."""
    tmp = tmp_path_factory.mktemp("search")
    start = mutated(tmp)
    _install_hook()
    a = watched(small_editor())
    run(tmp, start, a, "a")
    b = small_editor()
    run(tmp, start, b, "b")
    return tmp, start, a, b


def test_same_seed_same_proposals(runs):
    tmp, _start, a, b = runs
    assert a.proposals and a.proposals == b.proposals
    assert [r.get("proposed") for r in a.stats] == [r.get("proposed") for r in b.stats]
    # the ledger holds the same proposals in the same order: every proposal went through the gate
    from kintsugi.ledger import Ledger

    la = [p["diff"] for p in Ledger(tmp / "a/ledger.sqlite").proposals()]
    lb = [p["diff"] for p in Ledger(tmp / "b/ledger.sqlite").proposals()]
    assert la == lb and len(la) == len(a.proposals)


def test_seed_permutes_candidates_of_equal_rank(runs):
    from kintsugi.harness.search.candidates import Candidate as C

    cands = [C(0, "threshold", {"i": i}) for i in range(6)] + [C(1, "priority", {"i": 9})]
    e0, e5 = SearchEditor(0), SearchEditor(5)
    assert e0._order(cands) == cands
    again = SearchEditor(5)._order(cands)
    assert [c.diff for c in e5._order(cands)] == [c.diff for c in again]
    assert e5._order(cands)[-1].diff == {"i": 9}  # ranks are kept


def test_no_peeking_file_access_is_logged(runs):
    tmp, start, a, _b = runs
    box = (tmp / "a").resolve()
    allowed = {str(box / "kb/active.kb"), str(box / "summaries/failure_points.jsonl"), str(box / "editor_access.jsonl")}
    logged = {r["path"] for r in a.access_log}
    assert logged == {str(box / "kb/active.kb"), str(box / "summaries/failure_points.jsonl")}
    # what the process really opened while the editor ran: only sandbox files (besides Python's own modules)
    data = [p for p in OPENED if not p.startswith("<") and not p.endswith((".py", ".pyc", ".so", ".lark")) and "/lib/python" not in p and not p.startswith("/proc")]
    assert data and set(data) <= allowed, sorted(set(data) - allowed)
    for p in OPENED:
        assert "ledger.sqlite" not in p
        assert Path(p).name not in ("kitchen.kb", "kitchen_scaffold.kb", start.name)
    # the log is also written into the run directory, one row per read
    rows = [json.loads(l) for l in (box / "editor_access.jsonl").read_text().splitlines()]
    assert {r["path"] for r in rows} == logged and all(r["bytes"] for r in rows)


def test_editor_refuses_paths_outside_the_run_dir(tmp_path):
    from kintsugi.harness.editors import Round
    from kintsugi.harness.sandbox import Sandbox

    ed = SearchEditor(0)
    rnd = Round(1, Sandbox(tmp_path / "box"), "", lambda: "")
    with pytest.raises(EditorError, match="outside the run directory"):
        ed._read(rnd, KITCHEN)
    assert ed.access_log == []


def test_prescreen_skips_candidates_that_change_nothing(runs):
    tmp, start, ed, _b = runs
    kb = load_kb(start)
    v = Verifier("kitchen", Bank("kitchen", FOCUS), Bank("kitchen", PROTECT))
    v._evaluate(kb, v.focus)
    from kintsugi.harness.evidence import kept_points

    points = failure_points(v.records[(format_kb(kb), FOCUS)])
    # the editor's first round read the same evidence (and the successful episodes' kept states)
    assert len(points) + len(kept_points(v.records[(format_kb(kb), FOCUS)])) == ed.stats[0]["points"]
    base = Engine(check(kb))
    states = [State.of(p.facts, p.prev) for p in points]
    before = [outcome(base, s) for s in states]
    assert points and all(isinstance(p, FailurePoint) for p in points)
    # a priority move that keeps every rule's relative order changes no decision
    same = Candidate(1, "priority", {"op": "modify_priority", "layer": "L4", "key": "L4.rule.SearchUnvisited", "path": "priority", "payload": {"priority": 31}})
    assert ed.prescreen(kb, same, states, before) == []
    # a rule that opens the closed receptacle it stands at changes the failing decisions
    opens = Candidate(4, "rule", {"op": "add_rule", "layer": "L4", "key": "L4.rule.OpenAgain", "payload": "rule OpenAgain priority 96 when closed_here(R) do open(R)."})
    assert ed.prescreen(kb, opens, states, before)
    # a candidate that does not type-check is reported as such, not rolled out
    broken = Candidate(4, "rule", {"op": "add_rule", "layer": "L4", "key": "L4.rule.Bad", "payload": "rule Bad priority 1 when nope(R) do open(R)."})
    assert ed.prescreen(kb, broken, states, before) is None
    # the round's statistics count what was skipped, and nothing skipped was proposed
    row = ed.stats[0]
    assert row["screened"] >= row["no_change"] + row["apply_failed"] + 1
    assert row["no_change"] > 0
    proposed = ed.proposals[0]
    changed = ed.prescreen(kb, Candidate(0, "x", {k: v for k, v in proposed.items() if k not in ("evidence", "expected_effect")}), states, before)
    assert changed


def test_pattern_search_values_stay_in_bounds():
    t = ir.Threshold("patience", value=6, lo=2, hi=20)
    vals = pattern_values(t)
    assert vals[:4] == [7, 5, 8, 4] and all(2 <= v <= 20 and v != 6 for v in vals)
    assert len(vals) == len(set(vals)) and 2 in vals and 20 in vals


def test_editor_stops_without_failures(tmp_path):
    ed = small_editor()
    res = run(tmp_path, KITCHEN, ed, "run", rounds=3)
    assert res.rounds == [] and ed.proposals == []


def test_threshold_order_makes_large_moves_first():
    from kintsugi.harness.search.candidates import threshold_order

    t = ir.Threshold("near", value=150, lo=5, hi=200)
    vals = threshold_order(t)
    assert vals[:4] == [175, 163, 77, 113]  # half and a quarter of the way to each bound, upwards first
    assert vals[4:10] == [151, 149, 152, 148, 200, 5]  # then the pattern's first steps and the bounds
    assert len(vals) == len(set(vals)) and all(5 <= v <= 200 and v != 150 for v in vals)
    # after a move down, the moves down come first
    assert threshold_order(t, -1)[:6] == [77, 113, 175, 163, 149, 148]
    p = ir.Threshold("patience", value=6, lo=2, hi=20)
    assert threshold_order(p)[:2] == [13, 10]


def test_a_rejected_threshold_move_is_bisected_then_demoted():
    """Rejected half-way up: the quarter-way move up comes next, before every other candidate;
    once that is rejected too, thresholds are demoted like any rejected kind. An accepted move
    keeps its direction."""
    from kintsugi.harness.search.candidates import generate

    kb = load_kb(KITCHEN)
    ed = small_editor()
    ed._last_kind, ed._last_move = "threshold", ("sha0|L1.threshold.patience", 1, "L1.threshold.patience")
    ed._learn("verifier_rejected (focused_failed) (proposal 2):")
    assert ed._directions == {"L1.threshold.patience": 1} and not ed._penalty
    cands = generate(kb, [], ed._directions)
    assert cands[0].rank == -1 and cands[0].diff["key"] == "L1.threshold.patience"
    assert [c.diff["payload"]["value"] for c in cands if c.rank == -1][:2] == [13, 10]
    ed._last_kind, ed._last_move = "threshold", ("sha0|L1.threshold.patience", 1, "L1.threshold.patience")
    ed._learn("verifier_rejected (focused_failed) (proposal 3):")
    assert ed._directions == {} and ed._penalty == {"threshold": 2}
    assert all(c.rank >= 0 for c in generate(kb, [], ed._directions))
    ed._last_kind, ed._last_move = "threshold", ("sha1|L1.threshold.patience", -1, "L1.threshold.patience")
    ed._learn("accepted (proposal 4).")
    assert ed._directions == {"L1.threshold.patience": -1} and ed._penalty == {"threshold": 1}


def test_thresholds_reached_through_the_dependency_graph():
    """MetaWorld's default_gain is read only by the gain_of predicate of the operators'
    preconditions: it is reached from the decision at a site (the schema step and the operator
    of its action), and moving it is a changed decision for the screen (the same action, other
    arguments of the primitive call)."""
    np = pytest.importorskip("numpy")
    from kintsugi.domains.metaworld import observation as O
    from kintsugi.harness.search.candidates import Site, generate, reachable_thresholds

    kb = load_kb(ROOT / "kb" / "metaworld" / "metaworld.kb")
    first = [0.0, 0.6, 0.2, 1.0, -0.012, 0.689, 0.02, 1.0, 0.0, 0.0, 0.0] + [0.0] * 7
    facts = O.raw_facts(np.array(first + first + [-0.023, 0.879, 0.182], dtype=float), "pick_place_v3")
    st = State.of(facts, ())
    base = Engine(check(kb))
    d = base.decide(st, why_not=True)
    assert d.action == "open_reach(hover)"
    assert "default_gain" in reachable_thresholds(kb, ["L3.operator.open_reach"])
    point = FailurePoint("e", "pick", 0, "last", "action", d.rule_key, d.action, tuple(facts), ())
    moves = [c for c in generate(kb, [Site(point, d)]) if c.kind == "threshold" and c.diff["key"] == "L1.threshold.default_gain"]
    assert moves and moves[0].rank == 1 and moves[0].diff["payload"]["value"] == 55
    ed = small_editor()
    before = [outcome(base, st)]
    assert ed.prescreen(kb, moves[0], [st], before) == [0]
    moved = Engine(check(kb.replace_entries(tuple(ir.Threshold("default_gain", value=55, lo=1, hi=100) if e.key == "L1.threshold.default_gain" else e for e in kb.entries))))
    assert outcome(moved, st)[:2] == before[0][:2]  # the action alone did not change


#: two new kitchen rules that open a closed receptacle; with OpenHere deleted both change the
#: failing decisions, and the first also changes a decision of a successful focus episode
OPEN_SEEN = Candidate(1, "rule", {"op": "add_rule", "layer": "L4", "key": "L4.rule.OpenSeen", "payload": "rule OpenSeen priority 96 when closed_seen(R) do open(R)."})
OPEN_AGAIN = Candidate(1, "rule", {"op": "add_rule", "layer": "L4", "key": "L4.rule.OpenAgain", "payload": "rule OpenAgain priority 95 when closed_here(R), not rtype_of(R, fridge) do open(R)."})


def test_kept_points_make_a_safe_candidate_win(tmp_path, monkeypatch):
    """The focus bank's successful episodes are evidence too (``kept`` points): of two
    candidates that change the same failing decisions, the one that also changes decisions
    of successful episodes loses to the one that changes none of them (safe), although it
    comes first in evidence order. Without kept points (a gate that keeps no states) the
    first one is proposed: the kept points alone change the choice. (With OpenHere deleted,
    focus episode kitchen-0 still succeeds and passes a closed fridge: opening it changes
    that episode's decision, opening any other closed receptacle does not.)"""
    from kintsugi.harness.search import editor as editor_mod
    from kintsugi.harness.search.rollout import LocalVerifier

    start = mutated(tmp_path)
    unsafe, safe = OPEN_SEEN, OPEN_AGAIN
    monkeypatch.setattr(editor_mod, "generate", lambda kb, sites, directions=None: [unsafe, safe])
    chosen = {}
    for keep in (True, False):
        fb, pb = Bank("kitchen", FOCUS), Bank("kitchen", PROTECT)
        ed = SearchEditor(0, max_sites=8, quota=2, kind_screen=6)  # both candidates pass and are compared
        run(tmp_path, start, ed, f"keep{keep}", rounds=1, banks=(fb, pb), verifier=LocalVerifier("kitchen", fb, pb, smoke=0, keep_states=keep))
        points = (tmp_path / f"keep{keep}" / "summaries" / "failure_points.jsonl").read_text().splitlines()
        kept = [p for p in points if json.loads(p)["reason"] == "kept"]
        assert bool(kept) == keep
        chosen[keep] = ed.proposals[0]
        assert ed.stats[0]["kept_points"] == len(kept)
    assert chosen[False]["key"] == "L4.rule.OpenSeen"
    assert chosen[True]["key"] == "L4.rule.OpenAgain" and "safe on" in chosen[True]["expected_effect"]


def test_pool_verifier_keeps_states_of_focus_successes_only(tmp_path):
    """The pool-backed gate keeps the same light logs (the records come back from the workers):
    the focus bank's successful episodes have their states, the protect bank's have none."""
    from kintsugi.harness.evidence import kept_points

    kb = load_kb(mutated(tmp_path))
    v = Verifier("kitchen", Bank("kitchen", FOCUS), Bank("kitchen", PROTECT))
    v._evaluate(kb, v.focus)
    v._evaluate(kb, v.protect)
    focus = v.records[(format_kb(kb), FOCUS)]
    protect = v.records[(format_kb(kb), PROTECT)]
    ok = [r for r in focus if r.success]
    assert ok and all(r.steps_log and all(s.get("light") and "state" in s and "trace" not in s for s in r.steps_log) for r in ok)
    assert all(not r.steps_log for r in protect if r.success)
    kept = kept_points(focus)
    assert kept and {p.episode_id for p in kept} <= {r.episode_id for r in ok}
    assert sum(len(r.steps_log) for r in ok) == len(kept)  # every state of every successful episode (under the cap)
    cap = len(ok[0].steps_log)  # the cap takes whole episodes only
    small = kept_points(focus, cap=cap)
    assert 0 < len(small) <= cap and all(sum(p.episode_id == r.episode_id for p in small) in (0, len(r.steps_log)) for r in ok)


def test_key_penalty_demotes_the_rejected_entry_only():
    """key_penalty: a rejected edit of an entry demotes that entry's other edits (as well as
    its kind); a rejected threshold move demotes no entry (it has its own pattern search);
    an acceptance halves the demotions. Off (0) by default."""
    assert SearchEditor(0).key_penalty == 0
    ed = SearchEditor(0, key_penalty=2)
    ed._last_kind, ed._last_key = "guard_add", "L4.rule.GoToTarget"
    ed._learn("verifier_rejected (focused_failed) (proposal 1):")
    assert ed._key_penalty == {"L4.rule.GoToTarget": 2} and ed._penalty == {"guard_add": 2}
    ed._last_kind, ed._last_key = "priority", "L4.rule.GoToTarget"
    ed._learn("verifier_rejected (focused_failed) (proposal 2):")
    assert ed._key_penalty == {"L4.rule.GoToTarget": 4}
    ed._last_kind, ed._last_key, ed._last_move = "threshold", None, ("sha|L1.threshold.patience", 1, "L1.threshold.patience")
    ed._learn("verifier_rejected (focused_failed) (proposal 3):")  # bisected first: nothing demoted
    assert ed._key_penalty == {"L4.rule.GoToTarget": 4}
    ed._last_kind, ed._last_key = "guard_drop", "L4.rule.GrabTarget"
    ed._learn("accepted (proposal 4).")
    assert ed._key_penalty == {"L4.rule.GoToTarget": 2}
    off = SearchEditor(0)
    off._last_kind, off._last_key = "guard_add", "L4.rule.GoToTarget"
    off._learn("verifier_rejected (focused_failed) (proposal 1):")
    assert off._key_penalty == {} and off._penalty == {"guard_add": 2}


def test_threshold_demotion_by_key_demotes_only_the_threshold_moved():
    """threshold_demotion="key": a threshold move rejected after its bisection demotes that
    threshold only, not the kind (the default, "kind", demotes every threshold)."""
    ed = SearchEditor(0, threshold_demotion="key")
    for n in (1, 2):  # rejected, bisected; rejected again
        ed._last_kind, ed._last_move = "threshold", ("sha0|L1.threshold.open_pct", 1, "L1.threshold.open_pct")
        ed._learn(f"verifier_rejected (focused_failed) (proposal {n}):")
    assert ed._penalty == {} and ed._key_penalty == {"L1.threshold.open_pct": 2} and ed._directions == {}
    with pytest.raises(EditorError):
        SearchEditor(0, threshold_demotion="rule")


def test_an_entrys_demotion_orders_the_candidates_of_its_kind(tmp_path, monkeypatch):
    """With a quota of one passing candidate per kind, the kind's first passing candidate is
    the one compared: a demoted entry's candidate must not take that place, or the demotion
    would never let another edit of the same kind through."""
    from kintsugi.harness.search import editor as editor_mod

    start = mutated(tmp_path)
    monkeypatch.setattr(editor_mod, "generate", lambda kb, sites, directions=None: [OPEN_SEEN, OPEN_AGAIN])
    chosen = {}
    for demoted in (False, True):
        ed = SearchEditor(0, max_sites=8, quota=1, kind_screen=6, key_penalty=2)
        if demoted:
            ed._key_penalty = {"L4.rule.OpenSeen": 2}
        run(tmp_path, start, ed, f"demoted{demoted}", rounds=1)
        chosen[demoted] = ed.proposals[0]["key"]
    assert chosen == {False: "L4.rule.OpenSeen", True: "L4.rule.OpenAgain"}


def test_a_done_condition_that_held_in_a_failure_ranks_its_comparisons_first():
    """A task whose `done` condition holds at a failure site (its step is blocked with "task
    ... is done"): the comparisons of the predicates that condition names are rank-0 inversions,
    as those of a blocking literal are (reached only through the task's text, they were rank 1)."""
    from kintsugi.engine import parse_asp_state
    from kintsugi.syntax import kb_from_text
    from kintsugi.harness.search.candidates import Site, generate

    kb = kb_from_text(
        """
type item.
raw want(item).
raw got(item).
raw ngot(int).
raw ngoal(int).
primitive command(str).
skill GET(I: item) = command("get {I}").
skill WAIT = command("wait").
operator get(I: item) pre want(I) skill GET(I).
operator wait skill WAIT.
pred finished {
  finished :- ngoal(K), ngot(N), N < K.
}
task fetch(I: item) priority 60 when want(I)
  step take : do get(I) until got(I)
  done finished.
rule Plain priority 10 when want(_) do wait.
""",
        "done.kb",
    )
    st = parse_asp_state("want(apple). ngot(0). ngoal(1).")
    d = Engine(kb).decide(st, why_not=True)
    assert d.rule_key == "L4.rule.Plain" and any(f.text == "task fetch is done" for w in d.why_not for f in w.failures)
    point = FailurePoint("e", "t", 0, "last", "action", d.rule_key, d.action, tuple(st.facts), ())
    inv = [c for c in generate(kb, [Site(point, d)]) if c.kind == "cmp_invert" and c.diff["key"] == "L1.pred.finished"]
    assert [c.rank for c in inv] == [0, 0] and "N >= K" in inv[0].diff["payload"]
