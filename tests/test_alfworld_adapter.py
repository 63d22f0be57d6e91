"""Fast tests of the ALFWorld adapter (kintsugi.domains.alfworld) on real ALFWorld games."""

from __future__ import annotations

import collections
import json
import re
import sys
from pathlib import Path

import pytest

from kintsugi.domain import EpisodeSpec, PrimitiveCall
from kintsugi.domains import alfworld as alf
from kintsugi.domains.alfworld.data import FAMILIES, family_of, find_data_root, parse_task_dir
from kintsugi.domains.alfworld.errors import DomainError
from kintsugi.domains.alfworld.tokenizer import Tokenizer, command_key, parse_command, parse_task_line

HEAT_GAME = "valid_seen/pick_heat_then_place_in_recep-Apple-None-DiningTable-26/trial_T20190907_060234_011675"


def _data_or_skip() -> Path:
    try:
        return find_data_root()
    except DomainError as exc:
        pytest.skip(f"no ALFWorld data: {exc}")


def _contract() -> dict[str, int]:
    """Raw predicate name -> arity, read from contract.kb (text+admissible: contract_text.kb + adm_*)."""
    folder = Path(alf.__file__).parent
    text = "\n".join((folder / f).read_text(encoding="utf-8") for f in ("contract_text.kb", "contract.kb"))
    out = {}
    for m in re.finditer(r"^raw (\w+)(?:\(([^)]*)\))?", text, re.M):
        out[m.group(1)] = len([a for a in (m.group(2) or "").split(",") if a.strip()])
    return out


# ---------------------------------------------------------------------------
# registry, banks, families
# ---------------------------------------------------------------------------


def test_registered_domain():
    assert alf.DOMAIN is alf.AlfworldDomain
    assert alf.DOMAIN.name == "alfworld"


def test_bank_counts_and_families():
    _data_or_skip()
    dom = alf.DOMAIN()
    expected = {
        "valid_seen": (140, {"pick_and_place_simple": 35, "look_at_obj_in_light": 13,
                             "pick_clean_then_place_in_recep": 27, "pick_heat_then_place_in_recep": 16,
                             "pick_cool_then_place_in_recep": 25, "pick_two_obj_and_place": 24}),
        "valid_train": (200, {"pick_and_place_simple": 46, "look_at_obj_in_light": 19,
                              "pick_clean_then_place_in_recep": 37, "pick_heat_then_place_in_recep": 25,
                              "pick_cool_then_place_in_recep": 28, "pick_two_obj_and_place": 45}),
    }
    for bank, (n, fams) in expected.items():
        specs = dom.episodes(bank)
        assert len(specs) == n
        assert dict(collections.Counter(s.family for s in specs)) == fams
        assert all(s.horizon == 50 and s.domain == "alfworld" for s in specs)
        assert [s.episode_id for s in specs] == sorted(s.episode_id for s in specs)
        assert len({s.episode_id for s in specs}) == n
        assert bank in dom.banks()
    assert len(dom.episodes("valid_seen", families="look_at_obj_in_light")) == 13
    assert len(dom.episodes("valid_seen", limit=3)) == 3


def test_path_banks(tmp_path):
    root = _data_or_skip()
    dom = alf.DOMAIN()
    games = [s.params["gamefile"] for s in dom.episodes("valid_seen", limit=2)]
    assert [s.params["gamefile"] for s in dom.episodes(",".join(games))] == games
    listing = tmp_path / "games.txt"
    listing.write_text("# two games\n" + "\n".join(games) + "\n")
    specs = dom.episodes(str(listing))
    assert [s.params["gamefile"] for s in specs] == games
    assert specs[0].episode_id.startswith("valid_seen/") and specs[0].family
    folder = root / "json_2.1.1" / "valid_seen" / Path(HEAT_GAME).parent.name
    assert len(dom.episodes(str(folder))) >= 1


def test_game_lists_name_games_by_episode_id(tmp_path):
    """A listing may name games relative to the data root (the episode id), so one file
    works wherever the data is ($ALFWORLD_DATA or shared/data/alfworld)."""
    _data_or_skip()
    dom = alf.DOMAIN()
    specs = dom.episodes("valid_seen", limit=2)
    listing = tmp_path / "ids.txt"
    listing.write_text("# by id\n" + "\n".join(s.episode_id for s in specs) + "\n")
    got = dom.episodes("@" + str(listing))
    assert [s.episode_id for s in got] == [s.episode_id for s in specs]
    assert [s.params["gamefile"] for s in got] == [s.params["gamefile"] for s in specs]
    listing.write_text("valid_seen/no-such-task/trial_T0\n")
    with pytest.raises(DomainError, match="does not exist"):
        dom.episodes(str(listing))


def test_family_parsing():
    td = parse_task_dir("pick_heat_then_place_in_recep-Apple-None-DiningTable-26")
    assert (td.task_type, td.object_target, td.mrecep_target, td.parent_or_toggle, td.scene) == (
        "pick_heat_then_place_in_recep", "Apple", "", "DiningTable", "26")
    assert parse_task_dir("look_at_obj_in_light-CD-None-DeskLamp-302").parent_or_toggle == "DeskLamp"
    for fam in FAMILIES:
        assert family_of(f"/x/valid_seen/{fam}-Mug-None-Shelf-1/trial_T1/game.tw-pddl") == fam
    assert family_of("/tmp/game.tw-pddl") == ""


# ---------------------------------------------------------------------------
# tokenizer (strings copied from real ALFWorld games)
# ---------------------------------------------------------------------------

TASK_LINES = {
    "put a cd in shelf.": ("task_put", "cd", "shelf"),
    "put some tomato on microwave.": ("task_put", "tomato", "microwave"),
    "put a clean soapbar in cabinet.": ("task_clean", "soapbar", "cabinet"),
    "clean some lettuce and put it in fridge.": ("task_clean", "lettuce", "fridge"),
    "put a hot apple in fridge.": ("task_heat", "apple", "fridge"),
    "heat some apple and put it in diningtable.": ("task_heat", "apple", "diningtable"),
    "put a cool winebottle in garbagecan.": ("task_cool", "winebottle", "garbagecan"),
    "cool some mug and put it in coffeemachine.": ("task_cool", "mug", "coffeemachine"),
    "put two spraybottle in toilet.": ("task_two", "spraybottle", "toilet"),
    "find two remotecontrol and put them in armchair.": ("task_two", "remotecontrol", "armchair"),
    "look at alarmclock under the desklamp.": ("task_look", "alarmclock", "desklamp"),
    "examine the bowl with the desklamp.": ("task_look", "bowl", "desklamp"),
}


def test_task_lines_all_templates():
    for line, atom in TASK_LINES.items():
        facts = parse_task_line(line)
        assert ("task_text", line) in facts
        assert atom in facts, line
        assert len(facts) == 2


def test_task_lines_of_real_games_all_parse():
    root = _data_or_skip()
    by_family: dict[str, set[str]] = collections.defaultdict(set)
    pred_of = {"pick_and_place_simple": "task_put", "look_at_obj_in_light": "task_look",
               "pick_clean_then_place_in_recep": "task_clean", "pick_heat_then_place_in_recep": "task_heat",
               "pick_cool_then_place_in_recep": "task_cool", "pick_two_obj_and_place": "task_two"}
    games = sorted((root / "json_2.1.1" / "valid_seen").glob("*/*/game.tw-pddl"))[::7]
    for game in games:
        grammar = json.loads(game.read_text())["grammar"]
        line = re.search(r"Your task is to: ([^\"]*)\"", grammar).group(1)
        td = parse_task_dir(game.parent.parent.name)
        facts = parse_task_line(line)
        structured = [f for f in facts if f[0] != "task_text"]
        assert len(structured) == 1 and structured[0][0] == pred_of[td.task_type], line
        assert structured[0][1] == td.object_target.lower()
        by_family[td.task_type].add(structured[0][0])
    assert set(by_family) == set(FAMILIES)


INTRO = (
    "-= Welcome to TextWorld, ALFRED! =-\n\nYou are in the middle of a room. Looking quickly around you, you see "
    "a cabinet 2, a cabinet 1, a countertop 1, a fridge 1, a microwave 1, a sinkbasin 1, and a toaster 1.\n\n"
    "Your task is to: heat some apple and put it in diningtable."
)

OBSERVATIONS = {
    "You arrive at countertop 1. On the countertop 1, you see a butterknife 1, and a mug 1.": {
        ("obs_at", "countertop_1"), ("obs_see", "countertop_1", "butterknife_1"),
        ("obs_see", "countertop_1", "mug_1"), ("obj_type", "butterknife_1", "butterknife")},
    "You arrive at fridge 1. The fridge 1 is closed.": {("obs_at", "fridge_1"), ("obs_closed", "fridge_1")},
    "You open the microwave 1. The microwave 1 is open. In it, you see a egg 2, and a mug 2.": {
        ("obs_open", "microwave_1"), ("obs_see", "microwave_1", "egg_2"), ("obs_see", "microwave_1", "mug_2")},
    "You open the drawer 1. The drawer 1 is open. In it, you see nothing.": {
        ("obs_open", "drawer_1"), ("obs_empty", "drawer_1")},
    "You arrive at garbagecan 1. On the garbagecan 1, you see nothing.": {
        ("obs_at", "garbagecan_1"), ("obs_empty", "garbagecan_1")},
    "You close the fridge 1.": {("obs_closed", "fridge_1")},
    "You pick up the apple 1 from the diningtable 2.": {
        ("obs_holding", "apple_1"), ("obs_took", "apple_1", "diningtable_2")},
    "You move the apple 1 to the diningtable 1.": {("obs_put", "apple_1", "diningtable_1")},
    "You heat the apple 1 using the microwave 1.": {("obs_heated", "apple_1", "microwave_1")},
    "You cool the mug 1 using the fridge 1.": {("obs_cooled", "mug_1", "fridge_1")},
    "You clean the soapbar 2 using the sinkbasin 1.": {("obs_cleaned", "soapbar_2", "sinkbasin_1")},
    "You turn on the desklamp 1.": {("obs_on", "desklamp_1")},
    "You are carrying: a bowl 1.": {("obs_holding", "bowl_1")},
    "You are not carrying anything.": {("obs_hands_empty",)},
    "This is a hot apple 1.": {("obs_prop", "apple_1", "hot")},
    "This is a cold mug 1.": {("obs_prop", "mug_1", "cool")},
    "You are facing the shelf 2, and shelf 1. Next to it, you see nothing.": {
        ("obs_facing", "shelf_2"), ("obs_facing", "shelf_1")},
    "You are in the middle of a room. Looking quickly around you, you see nothing.": {("obs_middle",)},
    "Nothing happens.": {("obs_nothing",)},
}


def test_tokenizer_real_observations():
    tok = Tokenizer()
    intro = set(tok.observation(INTRO)) | set(tok.task(INTRO))
    assert ("task_heat", "apple", "diningtable") in intro
    assert ("obs_middle",) in intro
    assert {("obs_recep", r) for r in ("cabinet_2", "cabinet_1", "countertop_1", "fridge_1", "microwave_1",
                                       "sinkbasin_1", "toaster_1")} <= intro
    assert ("obj_type", "sinkbasin_1", "sinkbasin") in intro
    for text, expected in OBSERVATIONS.items():
        got = set(tok.observation(text))
        assert expected <= got, (text, expected - got)
        # nothing but the expected atoms and their obj_type companions
        assert {f for f in got if f[0] != "obj_type"} == {f for f in expected if f[0] != "obj_type"}, text
    assert tok.names.game_name("diningtable_2") == "diningtable 2"
    contract = _contract()
    for text in [INTRO, *OBSERVATIONS]:
        for fact in tok.observation(text) + tok.task(text):
            assert contract.get(fact[0]) == len(fact) - 1, fact


ADMISSIBLE = [
    "close microwave 1", "examine microwave 1", "go to cabinet 1", "help", "inventory", "look",
    "take egg 2 from microwave 1", "move bowl 1 to dresser 1", "use desklamp 1",
    "heat apple 1 with microwave 1", "cool mug 1 with fridge 1", "clean soapbar 1 with sinkbasin 1", "open fridge 1",
]


def test_admissible_commands():
    facts = set(Tokenizer().admissible(ADMISSIBLE))
    assert {("adm_close", "microwave_1"), ("adm_examine", "microwave_1"), ("adm_go", "cabinet_1"),
            ("adm_help",), ("adm_inventory",), ("adm_look",), ("adm_take", "egg_2", "microwave_1"),
            ("adm_put", "bowl_1", "dresser_1"), ("adm_use", "desklamp_1"),
            ("adm_heat", "apple_1", "microwave_1"), ("adm_cool", "mug_1", "fridge_1"),
            ("adm_clean", "soapbar_1", "sinkbasin_1"), ("adm_open", "fridge_1"),
            ("obj_type", "egg_2", "egg")} <= facts
    contract = _contract()
    assert all(contract.get(f[0]) == len(f) - 1 for f in facts)
    assert command_key("take apple_1 from countertop_1") == command_key("take apple 1 from countertop 1")
    assert parse_command("put apple 1 in fridge 1") == ("put", ("apple 1", "fridge 1"))


# ---------------------------------------------------------------------------
# one real game, end to end
# ---------------------------------------------------------------------------


def _heat_spec() -> EpisodeSpec:
    root = _data_or_skip()
    pytest.importorskip("textworld")
    pytest.importorskip("alfworld")
    specs = [s for s in alf.DOMAIN().episodes("valid_seen") if s.episode_id == HEAT_GAME]
    assert specs, HEAT_GAME
    assert Path(specs[0].params["gamefile"]).resolve().is_relative_to(Path(root).resolve())
    return specs[0]


def _cmd(text: str) -> tuple[PrimitiveCall, ...]:
    return (PrimitiveCall("command", (text,)),)


def test_env_reset_steps_and_success():
    spec = _heat_spec()
    env = alf.DOMAIN().make_env(spec)
    argv = list(sys.argv)
    try:
        obs = env.reset()
        assert sys.argv == argv  # fast_downward's translator rewrites sys.argv; the env restores it
        facts = set(obs.facts)
        assert ("task_heat", "apple", "diningtable") in facts
        assert ("obs_recep", "microwave_1") in facts and ("adm_go", "microwave_1") in facts
        assert "Your task is to: heat some apple" in obs.text
        contract = _contract()
        assert all(contract.get(f[0]) == len(f) - 1 for f in obs.facts)

        r = env.execute(_cmd("go to diningtable_2"))
        f = set(r.observation.facts)
        assert ("obs_at", "diningtable_2") in f and ("obs_see", "diningtable_2", "apple_1") in f
        assert ("adm_take", "apple_1", "diningtable_2") in f
        assert ("task_heat", "apple", "diningtable") in f  # task atoms repeat every step
        assert not r.done and not r.success and not r.invalid

        r = env.execute(_cmd("take apple_2 from diningtable_2"))  # not admissible
        assert r.invalid and ("obs_nothing",) in r.observation.facts

        r = env.execute(_cmd("take apple_1 from diningtable_2"))
        assert ("obs_holding", "apple_1") in r.observation.facts
        env.execute(_cmd("go to microwave_1"))
        r = env.execute(_cmd("heat apple_1 with microwave_1"))
        assert ("obs_heated", "apple_1", "microwave_1") in r.observation.facts
        env.execute(_cmd("go to diningtable_1"))
        r = env.execute(_cmd("move apple_1 to diningtable_1"))
        assert r.success and r.done and r.reward > 0
        assert env.steps == 7
        assert env.log[2][0] == "take apple 1 from diningtable 2"  # normalised names mapped back
    finally:
        env.close()


def test_s0_requests_no_privileged_info():
    spec = _heat_spec()
    env = alf.DOMAIN().make_env(spec)
    try:
        env.reset()
        for infos in (env.request_infos, env._env.request_infos):
            for name in ("facts", "policy_commands", "game", "win_facts", "fail_facts", "description",
                         "inventory", "location", "entities", "typed_entities", "objective",
                         "possible_admissible_commands", "possible_commands", "intermediate_reward",
                         "command_templates", "verbs", "score", "max_score", "lost", "moves", "last_action",
                         "last_command", "feedback"):
                assert not getattr(infos, name), name
            assert infos.won and infos.admissible_commands
            assert list(infos.extras) == ["gamefile"]
            assert not {"walkthrough", "expert_plan"} & set(infos.extras)
        assert set(env.last_infos) <= {"won", "admissible_commands", "extra.gamefile"}
        # the game file path reaches the env (AlfredInfos) but no raw fact
        assert not any("tw-pddl" in str(v) for f in env.last.observation.facts for v in f)
    finally:
        env.close()


# ---------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------


def test_missing_data_folder(monkeypatch, tmp_path):
    monkeypatch.setenv("ALFWORLD_DATA", str(tmp_path / "nowhere"))
    # the walk up from tmp_path can only fail where no ancestor of it holds shared/data
    # (CI may place its clone, and shared/ beside it, under the same temporary folder)
    if not any((p / "shared" / "data" / "alfworld").is_dir() for p in [tmp_path, *tmp_path.parents]):
        with pytest.raises(DomainError, match="ALFWorld data not found: set ALFWORLD_DATA") as err:
            find_data_root(search_from=[tmp_path])
        assert str(tmp_path / "nowhere") in str(err.value)
    with pytest.raises(DomainError, match="has no json_2.1.1"):
        alf.DOMAIN(data_root=tmp_path / "nowhere").episodes("valid_seen")
    with pytest.raises(DomainError, match="json_2.1.1"):
        alf.DOMAIN(data_root=tmp_path).episodes("valid_seen")
    (tmp_path / "json_2.1.1" / "valid_seen").mkdir(parents=True)
    with pytest.raises(DomainError, match="split 'valid_unseen' not found"):
        alf.DOMAIN(data_root=tmp_path).episodes("valid_unseen")
    with pytest.raises(DomainError, match="does not exist"):
        alf.DOMAIN(data_root=tmp_path).episodes(str(tmp_path / "missing" / "game.tw-pddl"))


def test_broken_game_file(tmp_path):
    pytest.importorskip("textworld")
    game = tmp_path / "json_2.1.1" / "valid_seen" / "pick_and_place_simple-Mug-None-Shelf-1" / "trial_T1" / "game.tw-pddl"
    game.parent.mkdir(parents=True)
    game.write_text('{"pddl_domain": "(define', encoding="utf-8")
    dom = alf.DOMAIN(data_root=tmp_path)
    specs = dom.episodes("valid_seen")
    assert len(specs) == 1 and specs[0].family == "pick_and_place_simple"
    with pytest.raises(DomainError, match="not valid JSON"):
        dom.make_env(specs[0]).reset()
    game.write_text('{"grammar": ""}', encoding="utf-8")
    with pytest.raises(DomainError, match="lacks pddl_domain, pddl_problem"):
        dom.make_env(specs[0]).reset()


# ---------------------------------------------------------------------------
# the seed KB (kb/alfworld/alfworld.kb)
# ---------------------------------------------------------------------------

KB_PATH = Path(__file__).resolve().parents[1] / "kb" / "alfworld" / "alfworld.kb"


def test_kb_type_checks_and_uses_only_the_contract():
    import kintsugi.engine as engine_mod
    eng = engine_mod.Engine.from_file(KB_PATH)
    raws = {e.name for e in eng.kb.entries if type(e).__name__ == "Raw"}
    assert raws == set(_contract())
    assert alf.DOMAIN().default_kb() == str(KB_PATH)


def test_kb_solves_one_real_game():
    spec = _heat_spec()
    import kintsugi.engine as engine_mod
    import kintsugi.runner as runner
    rec = runner.run_episode(engine_mod.Engine.from_file(KB_PATH), alf.DOMAIN(), spec)
    assert rec.error is None
    assert rec.success and rec.steps <= 12 and rec.invalid_actions == 0
