"""The ALFWorld S0 contract ``text``: no admissible-command list, the KB reads the text alone.

Fast tests: the contract files and the KB roots (no game needed), the KB's handling of
rejected commands on a small scripted room that answers in ALFWorld's sentences (no
textworld needed), and the real adapter on one real game (skipped without the data).
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from kintsugi.domain import BankOptions, EpisodeSpec, PrimitiveCall
from kintsugi.domains import alfworld as alf
from kintsugi.domains.alfworld.env import POLICY_INFOS_BY_S0, S0_CONTRACTS, check_s0
from kintsugi.domains.alfworld.errors import DomainError
from kintsugi.domains.alfworld.tokenizer import Tokenizer, parse_command
from kintsugi.engine import Engine, State
from kintsugi.syntax import kb_from_modules, load_modules

ROOT = Path(__file__).resolve().parents[1]
KB_TEXT = ROOT / "kb" / "alfworld" / "alfworld_text.kb"
KB_ADM = ROOT / "kb" / "alfworld" / "alfworld.kb"
HEAT_GAME = "valid_seen/pick_heat_then_place_in_recep-Apple-None-DiningTable-26/trial_T20190907_060234_011675"


def _raws(path: Path) -> dict[str, int]:
    text = path.read_text(encoding="utf-8")
    return {m.group(1): len([a for a in (m.group(2) or "").split(",") if a.strip()])
            for m in re.finditer(r"^raw (\w+)(?:\(([^)]*)\))?", text, re.M)}


TEXT_RAWS = _raws(Path(alf.__file__).parent / "contract_text.kb")


@pytest.fixture(scope="module")
def text_engine() -> Engine:
    return Engine.from_file(KB_TEXT)


# ---------------------------------------------------------------------------
# contracts, options, KB roots
# ---------------------------------------------------------------------------


def test_text_contract_has_no_command_list():
    assert TEXT_RAWS and not [r for r in TEXT_RAWS if r.startswith("adm_")]
    adm = {**TEXT_RAWS, **_raws(Path(alf.__file__).parent / "contract.kb")}
    assert set(adm) - set(TEXT_RAWS) == {r for r in adm if r.startswith("adm_")} != set()


def test_policy_infos_per_contract():
    assert POLICY_INFOS_BY_S0["text"] == {"won": True, "extras": ["gamefile"]}
    assert POLICY_INFOS_BY_S0["text+admissible"]["admissible_commands"] is True
    assert set(S0_CONTRACTS) == set(POLICY_INFOS_BY_S0) and check_s0(None) == "text+admissible"
    with pytest.raises(DomainError, match="unknown ALFWorld S0 contract 'admissible'; choose one of: text, text\\+admissible"):
        check_s0("admissible")


def test_domain_picks_kb_and_contract_from_s0():
    dom = alf.DOMAIN()
    assert dom.default_kb() == dom.default_kb(s0="text+admissible") == str(KB_ADM)
    assert dom.default_kb(s0="text") == str(KB_TEXT)
    assert Path(dom.contract_kb(s0="text")).name == "contract_text.kb"
    assert Path(dom.contract_kb()).name == "contract.kb"
    with pytest.raises(DomainError, match="unknown ALFWorld S0"):
        dom.default_kb(s0="pddl")


def test_text_kb_reads_only_the_text_contract(text_engine):
    raws = {e.name for e in text_engine.kb.entries if type(e).__name__ == "Raw"}
    assert raws == set(TEXT_RAWS)


FLOOR_LAMP_RULES = {"L4.rule.LookForLamp", "L4.rule.VisitForLampLikely", "L4.rule.VisitForLampPlausible", "L4.rule.VisitForLamp"}


def test_both_contracts_share_l1_to_l7():
    """Same L2 and the same policy (L1, L4, L5, L7) entry for entry; text adds the floor-lamp look rules."""
    text = {e.key: e for e in kb_from_modules(load_modules(KB_TEXT)).entries}
    adm = {e.key: e for e in kb_from_modules(load_modules(KB_ADM)).entries}
    for layer in ("L1", "L2", "L4", "L5", "L7"):
        a = {k for k, e in adm.items() if e.layer == layer}
        t = {k for k, e in text.items() if e.layer == layer}
        assert a <= t, layer
        assert {k for k in t - a} == (FLOOR_LAMP_RULES if layer == "L4" else set()), layer
    # the L3 operators are shared too: the contracts differ in S0 and in the L0 the preconditions read
    assert {k for k, e in adm.items() if e.layer == "L3"} == {k for k, e in text.items() if e.layer == "L3"}


# ---------------------------------------------------------------------------
# a scripted room in ALFWorld's sentences: rejected commands, co-located receptacles
# ---------------------------------------------------------------------------


@dataclass
class Room:
    """A tiny ALFWorld-like text game: receptacles at spots, objects in them, doors, one hand."""

    spots: dict[str, str]  # receptacle -> spot
    contents: dict[str, list[str]]
    closed: set[str] = field(default_factory=set)
    task: str = "put some pen on desk."
    goal: tuple[str, str] = ("pen", "desk")
    floor: dict[str, list[str]] = field(default_factory=dict)  # spot -> objects standing beside it
    at: str | None = None
    holding: str | None = None
    lit: bool = False
    sent: list[tuple[str, str]] = field(default_factory=list)

    def opening(self) -> str:
        listed = ", ".join(f"a {r}" for r in self.spots)
        return (f"-= Welcome to TextWorld, ALFRED! =-\n\nYou are in the middle of a room. Looking quickly around you, "
                f"you see {listed}.\n\nYour task is to: {self.task}")

    def _list(self, r: str) -> str:
        items = self.contents.get(r, [])
        return ", ".join(f"a {o}" for o in items) if items else "nothing"

    def _view(self, r: str) -> str:
        if r in self.closed:
            return f"The {r} is closed."
        return f"On the {r}, you see {self._list(r)}."

    def here(self, r: str) -> bool:
        return self.at is not None and self.spots.get(r) == self.spots[self.at]

    def step(self, cmd: str) -> str:
        out = self._step(cmd)
        self.sent.append((cmd, out))
        return out

    def _step(self, cmd: str) -> str:
        parsed = parse_command(cmd)
        nothing = "Nothing happens."
        if parsed is None:
            return nothing
        verb, args = parsed
        if verb == "go":
            r = args[0]
            if r not in self.spots or self.here(r):
                return nothing
            self.at = r
            return f"You arrive at {r}. {self._view(r)}"
        if verb == "open" and self.here(args[0]) and args[0] in self.closed:
            self.closed.discard(args[0])
            return f"You open the {args[0]}. The {args[0]} is open. In it, you see {self._list(args[0])}."
        if verb == "examine" and args[0] in self.spots and self.here(args[0]):
            return self._view(args[0])
        if verb == "take":
            o, r = args
            if self.holding is None and self.here(r) and r not in self.closed and o in self.contents.get(r, []):
                self.contents[r].remove(o)
                self.holding = o
                return f"You pick up the {o} from the {r}."
        if verb == "put":
            o, r = args
            if self.holding == o and self.here(r) and r not in self.closed:
                self.contents.setdefault(r, []).append(o)
                self.holding = None
                return f"You move the {o} to the {r}."
        if verb == "inventory":
            return f"You are carrying: a {self.holding}." if self.holding else "You are not carrying anything."
        if verb == "look":
            if self.at is None:
                return "You are in the middle of a room. Looking quickly around you, you see nothing."
            spot = self.spots[self.at]
            facing = ", and ".join(r for r, sp in self.spots.items() if sp == spot)
            near = ", ".join(f"a {o}" for o in self.floor.get(spot, [])) or "nothing"
            return f"You are facing the {facing}. Next to it, you see {near}."
        if verb == "use" and self.at is not None and args[0] in self.floor.get(self.spots[self.at], []):
            self.lit = True
            return f"You turn on the {args[0]}."
        return nothing

    @property
    def won(self) -> bool:
        o, r = self.goal
        if self.task.startswith("look at"):
            return self.lit and bool(self.holding and self.holding.startswith(o + " "))
        return any(x.startswith(o + " ") for rr, xs in self.contents.items() if rr.startswith(r + " ") for x in xs)


def play(engine: Engine, room: Room, horizon: int = 30) -> Room:
    """Roll the KB out on the scripted room the way the runner does (text contract facts only)."""
    tok = Tokenizer()
    task = tok.task(room.opening())
    obs = room.opening()
    prev: tuple = ()
    for _ in range(horizon):
        facts = [*task, *tok.observation(obs)]
        assert all(TEXT_RAWS.get(f[0]) == len(f) - 1 for f in facts), facts
        d = engine.decide(State.of(facts, prev), trace=False)
        assert d.status == "action", d.status
        (call,) = d.calls
        cmd = " ".join(tok.names.game_name(w) if w in tok.names.names else w for w in call.args[0].split())
        obs = room.step(cmd)
        prev = d.fields
        if room.won:
            break
    return room


def _no_rejected_repeat(room: Room) -> None:
    """A rejected command is not sent again before the agent has arrived somewhere new."""
    rejected: set[str] = set()
    for cmd, out in room.sent:
        assert cmd not in rejected, f"{cmd!r} sent again after the game rejected it: {room.sent}"
        if out.startswith("Nothing happens"):
            rejected.add(cmd)
        elif out.startswith("You arrive at") or out.startswith("You open"):
            rejected.clear()


def test_colocated_receptacle_is_examined_not_retried(text_engine):
    # shelf 2 stands at shelf 1's spot: "go to shelf 2" from there is rejected, the pen is on shelf 2
    room = Room(spots={"shelf 1": "s", "shelf 2": "s", "desk 1": "d", "drawer 1": "r"},
                contents={"shelf 1": [], "shelf 2": ["pen 1"], "desk 1": ["book 1"], "drawer 1": []},
                closed={"drawer 1"})
    play(text_engine, room)
    assert room.won, room.sent
    _no_rejected_repeat(room)
    cmds = [c for c, _ in room.sent]
    rejected = [c for c, out in room.sent if out == "Nothing happens."]
    assert rejected == ["go to shelf 2"]  # the one co-location probe (desk, then shelf 1, then shelf 2)
    assert cmds[cmds.index("go to shelf 2") + 1] == "examine shelf 2"  # recovered: looked where it stands
    assert "inventory" not in cmds  # an expected rejection is not a surprise
    assert cmds[-2:] == ["go to desk 1", "move pen 1 to desk 1"]


def test_closed_goal_receptacle_is_opened_before_the_put(text_engine):
    room = Room(spots={"countertop 1": "c", "drawer 1": "r"}, contents={"countertop 1": ["apple 1"], "drawer 1": []},
                closed={"drawer 1"}, task="put a apple in drawer.", goal=("apple", "drawer"))
    play(text_engine, room)
    assert room.won and not [c for c, out in room.sent if out == "Nothing happens."], room.sent
    cmds = [c for c, _ in room.sent]
    # "The drawer 1 is closed." on arrival: open it, then put (no rejected put first)
    assert cmds == ["go to countertop 1", "take apple 1 from countertop 1", "go to drawer 1", "open drawer 1",
                    "move apple 1 to drawer 1"]


def test_surprising_rejection_rereads_the_hands_and_moves_on(text_engine):
    """The room takes the pen away behind the agent's back: the take is rejected, counted, not repeated."""
    room = Room(spots={"shelf 1": "s", "desk 1": "d", "sidetable 1": "t"},
                contents={"shelf 1": ["pen 1"], "desk 1": [], "sidetable 1": ["pen 2"]})
    real_step = room._step

    def vanishing(cmd: str) -> str:
        out = real_step(cmd)
        if cmd == "go to shelf 1":
            room.contents["shelf 1"].remove("pen 1")  # gone after the description was printed
        return out

    room._step = vanishing  # type: ignore[method-assign]
    play(text_engine, room)
    assert room.won, room.sent
    _no_rejected_repeat(room)
    cmds = [c for c, _ in room.sent]
    i = cmds.index("take pen 1 from shelf 1")
    assert room.sent[i][1] == "Nothing happens." and cmds[i + 1] == "inventory"  # the monitor's recovery
    assert cmds.count("take pen 1 from shelf 1") == 1


def test_floor_lamp_found_by_looking_around(text_engine):
    """A floor lamp is on no receptacle: the text names it only after a look ("Next to it, you see ...")."""
    room = Room(spots={"desk 1": "d", "sidetable 1": "t", "sidetable 2": "t", "bed 1": "b", "dresser 1": "r"},
                contents={"desk 1": ["pen 1"], "sidetable 1": [], "sidetable 2": [], "bed 1": [], "dresser 1": []},
                floor={"t": ["floorlamp 1"]}, task="look at pen under the floorlamp.", goal=("pen", "floorlamp"))
    play(text_engine, room)
    assert room.won, room.sent
    cmds = [c for c, _ in room.sent]
    assert cmds[-1] == "use floorlamp 1" and cmds[-2] == "look"
    assert cmds.count("look") <= 3  # one look per spot, the likely spots (side tables) first
    assert not [c for c, out in room.sent if out == "Nothing happens."]


def test_rejections_are_counted_in_the_belief_state(text_engine):
    tok = Tokenizer()
    room = Room(spots={"shelf 1": "s", "shelf 2": "s"}, contents={"shelf 1": [], "shelf 2": []})
    facts = [*tok.task(room.opening()), *tok.observation(room.opening())]
    d = text_engine.decide(State.of(facts, ()), trace=False)
    assert ("rejections", 0) in d.fields
    d2 = text_engine.decide(State.of([*tok.task(room.opening()), ("obs_nothing",)], d.fields), trace=False)
    assert ("rejections", 1) in d2.fields


# ---------------------------------------------------------------------------
# the real adapter under the text contract (needs the ALFWorld data and textworld)
# ---------------------------------------------------------------------------


def _text_spec() -> EpisodeSpec:
    pytest.importorskip("textworld")
    from kintsugi.domains.alfworld.data import find_data_root

    try:
        find_data_root()
    except DomainError as exc:
        pytest.skip(f"no ALFWorld data: {exc}")
    (spec,) = alf.DOMAIN().specs(HEAT_GAME, BankOptions(s0="text"))
    assert spec.params["s0"] == "text"
    return spec


def test_text_env_requests_won_and_gamefile_only():
    spec = _text_spec()
    env = alf.DOMAIN().make_env(spec)
    argv = list(sys.argv)
    try:
        obs = env.reset()
        assert sys.argv == argv
        for infos in (env.request_infos, env._env.request_infos):
            assert infos.won and not infos.admissible_commands
            assert list(infos.extras) == ["gamefile"]
            for name in ("facts", "policy_commands", "game", "description", "inventory", "location", "entities",
                         "objective", "possible_admissible_commands", "possible_commands", "command_templates",
                         "intermediate_reward", "feedback", "last_command"):
                assert not getattr(infos, name), name
        assert set(env.last_infos) <= {"won", "extra.gamefile"}
        facts = set(obs.facts)
        assert ("obs_recep", "microwave_1") in facts and ("task_heat", "apple", "diningtable") in facts
        assert all(TEXT_RAWS.get(f[0]) == len(f) - 1 for f in facts)
        r = env.execute((PrimitiveCall("command", ("take apple_1 from diningtable_2",)),))  # not there yet
        assert r.invalid and r.feedback.startswith("Nothing happens") and ("obs_nothing",) in r.observation.facts
        r = env.execute((PrimitiveCall("command", ("go to diningtable_2",)),))
        assert not r.invalid and ("obs_see", "diningtable_2", "apple_1") in r.observation.facts
        assert not any(f[0].startswith("adm_") for f in r.observation.facts)
        assert env.invalid_count == 1 and env.admissible == []
        assert env.log[0][0] == "take apple 1 from diningtable 2"  # the game's grammar, names mapped back
    finally:
        env.close()


def test_text_kb_solves_one_real_game():
    import kintsugi.runner as runner

    spec = _text_spec()
    rec = runner.run_episode(Engine.from_file(KB_TEXT), alf.DOMAIN(), spec)
    assert rec.error is None and rec.success and rec.steps <= 12 and rec.invalid_actions == 0


def test_cli_rejects_an_unknown_contract(capsys):
    from kintsugi.cli import main

    _text_spec()
    assert main(["run", "--domain", "alfworld", "--bank", HEAT_GAME, "--s0", "admissible", "--no-progress"]) == 5
    assert "unknown ALFWorld S0 contract" in capsys.readouterr().err
