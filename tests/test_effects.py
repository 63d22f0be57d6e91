"""L3 effects are checked: after each step the chosen operator's effects are compared with
the atoms derived from the next state; a mismatch is an expectation failure that the
decision, the runner's record and monitors (through ``failed_effect(Op)``) all see."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from kintsugi.ablation import ablate
from kintsugi.checker import check
from kintsugi.domain import Domain, EpisodeSpec, Observation, StepResult
from kintsugi.engine import Engine, trace_within_kb
from kintsugi.errors import KBTypeError
from kintsugi.runner import run_episode
from kintsugi.syntax import kb_from_text

BOX = """
type box.
type tool.
object lid_tool : tool.
raw shut(box).
raw open_obs(box).
raw holding(tool).
raw prize(box).
primitive command(str).
pred is_open(box) { is_open(B) :- open_obs(B). }
pred has_tool(tool) { has_tool(T) :- holding(T). }
skill OPEN(B: box) = command("open {B}").
skill TAKE(B: box) = command("take from {B}").
skill LOOK = command("look").
operator open(B: box) pre shut(B), holding(T) eff is_open(B), not shut(B), has_tool(T) skill OPEN(B).
operator take(B: box) pre prize(B), is_open(B) skill TAKE(B).
operator look skill LOOK.
rule Take priority 20 when prize(B) do take(B).
rule Open priority 10 when shut(B) do open(B).
rule Idle priority 0 do look.
monitor open_failed priority 90 when failed_effect(open) recover do look.
"""


@pytest.fixture(scope="module")
def engine():
    return Engine(kb_from_text(BOX, "box.kb"))


def test_failed_effect_is_derived_and_reported(engine):
    d = engine.decide(_bad_state())
    assert d.rule_key == "L5.monitor.open_failed"
    assert d.action == "look"
    # the positive effect and the negative one both failed; the tool-held effect (a `pre` variable) held
    assert d.failed_effects == ("open(b1): is_open(b1)", "open(b1): not shut(b1)")
    assert trace_within_kb(d, engine.kb) == []
    texts = [n.text for n in d.trace.walk()]
    assert any("failed_effect(open)" in t for t in texts)
    assert any(t == "prev did(open(b1))" for t in texts)  # the previous decision, from the `did` field


def _bad_state():
    from kintsugi.engine import parse_asp_state

    return parse_asp_state("shut(b1). holding(lid_tool). prev(did(open(b1))).")


def test_effect_holds_no_failure(engine):
    from kintsugi.engine import parse_asp_state

    d = engine.decide(parse_asp_state("open_obs(b1). prize(b1). holding(lid_tool). prev(did(open(b1)))."))
    assert d.failed_effects == ()
    assert d.rule_key == "L4.rule.Take"


def test_existential_effect_over_a_pre_variable(engine):
    from kintsugi.engine import parse_asp_state

    # the tool is gone after the step: has_tool(T) for T bound by `pre` holds for no T
    d = engine.decide(parse_asp_state("open_obs(b1). prize(b1). prev(did(open(b1)))."))
    assert d.failed_effects == ("open(b1): has_tool(T)",)
    assert d.rule_key == "L5.monitor.open_failed"


def test_no_previous_action_no_failure(engine):
    from kintsugi.engine import parse_asp_state

    d = engine.decide(parse_asp_state("shut(b1). holding(lid_tool)."))
    assert d.failed_effects == ()
    assert d.rule_key == "L4.rule.Open"
    assert d.effects[:2] == ("is_open(b1)", "not shut(b1)")


def test_ablating_l3_removes_the_check_and_changes_the_decision():
    from kintsugi.engine import parse_asp_state

    ablated = Engine(ablate(kb_from_text(BOX, "box.kb"), layer="L3"))
    d = ablated.decide(_bad_state())
    assert d.failed_effects == ()
    assert d.rule_key == "L4.rule.Open"  # without effects nothing tells the policy the open failed


def test_fast_path_and_clingo_agree_on_effect_failures(engine):
    slow = Engine(kb_from_text(BOX, "box.kb"), fast=False)
    for st in (_bad_state(),):
        a, b = engine.decide(st), slow.decide(st)
        assert (a.action, a.rule_key, a.failed_effects) == (b.action, b.rule_key, b.failed_effects)


def test_failed_effect_is_reserved_and_typed():
    with pytest.raises(KBTypeError):
        check(kb_from_text(BOX + "\npred failed_effect(box) { failed_effect(B) :- shut(B). }\n", "dup.kb"))
    with pytest.raises(KBTypeError):  # arity is checked
        check(kb_from_text(BOX + "\nrule Bad priority 5 when failed_effect(open, x) do look.\n", "arity.kb"))


def test_effect_cycle_through_negation_is_rejected():
    bad = BOX.replace("pred is_open(box) { is_open(B) :- open_obs(B). }", "pred is_open(box) { is_open(B) :- open_obs(B), not failed_effect(open). }")
    with pytest.raises(KBTypeError, match="non-stratified"):
        check(kb_from_text(bad, "cycle.kb"))


# ------------------------------------------------------------------ the runner


@dataclass
class _StickyEnv:
    """A box whose lid stays shut on the first `open` and opens on the second."""

    tries: int = 0
    opened: bool = False

    def obs(self) -> Observation:
        facts = (("holding", "lid_tool"),) + ((("open_obs", "b1"), ("prize", "b1")) if self.opened else (("shut", "b1"),))
        return Observation(facts)

    def reset(self) -> Observation:
        return self.obs()

    def execute(self, calls) -> StepResult:
        cmd = calls[0].args[0]
        if cmd == "open b1":
            self.tries += 1
            self.opened = self.tries >= 2
        if cmd == "take from b1":
            return StepResult(self.obs(), 1.0, True, True, feedback="got it")
        return StepResult(self.obs(), 0.0, False, False)

    def close(self) -> None:
        pass


class _BoxDomain(Domain):
    name = "box"

    def banks(self):
        return {"one": "one sticky box"}

    def episodes(self, bank, **options):
        return [EpisodeSpec("box", "one", "box-0", 10)]

    def make_env(self, spec):
        return _StickyEnv()

    def default_kb(self):
        return None


def test_runner_records_effect_failures(engine):
    spec = EpisodeSpec("box", "one", "box-0", 10)
    rec = run_episode(engine, _BoxDomain(), spec, save_traces="all", budgets=None)
    assert rec.success
    assert rec.effect_failures == 1
    actions = [s.get("action") for s in rec.steps_log]
    assert actions == ["open(b1)", "look", "open(b1)", "take(b1)"]
    assert rec.steps_log[0]["effect_failed"] == ["open(b1): is_open(b1)", "open(b1): not shut(b1)"]
    assert rec.steps_log[1]["rule"] == "L5.monitor.open_failed"
    assert "effect_failed" not in rec.steps_log[2]
    assert rec.summary_dict()["effect_failures"] == 1


def test_runner_without_l3_counts_nothing():
    ablated = Engine(ablate(kb_from_text(BOX, "box.kb"), layer="L3"))
    rec = run_episode(ablated, _BoxDomain(), EpisodeSpec("box", "one", "box-0", 10), save_traces="all", budgets=None)
    assert rec.success and rec.effect_failures == 0
    assert [s.get("action") for s in rec.steps_log] == ["open(b1)", "open(b1)", "take(b1)"]


# ------------------------------------------------------------------ what editors read


class _NeverOpens(_StickyEnv):
    def execute(self, calls) -> StepResult:
        return StepResult(self.obs(), 0.0, False, False)


class _StuckDomain(_BoxDomain):
    def make_env(self, spec):
        return _NeverOpens()


def test_failure_summaries_and_points_show_effect_failures():
    from harness.evidence import episode_points
    from harness.summaries import episode_summary, layer_hint

    plain = Engine(kb_from_text(BOX.replace("monitor open_failed", "// monitor open_failed"), "nomon.kb"))
    rec = run_episode(plain, _StuckDomain(), EpisodeSpec("box", "one", "box-0", 4), budgets=None)
    assert not rec.success and rec.effect_failures == 3  # the 4th step's effect is never observed
    assert layer_hint(rec).startswith("L3 (operator effects did not hold after 3 step(s)")
    text = episode_summary(rec)
    assert "expected effect did not hold: open(b1): is_open(b1); open(b1): not shut(b1)" in text
    points = episode_points(rec)
    assert [p.step for p in points if p.reason == "effect"] == [1]
