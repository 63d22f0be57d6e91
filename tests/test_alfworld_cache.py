"""The per-process ALFWorld game cache (kintsugi.domains.alfworld.env.GameCache) gives the
episodes a freshly loaded game gives, byte for byte, including after a divergence."""

from __future__ import annotations

from pathlib import Path

import pytest

from kintsugi.domain import EpisodeSpec, PrimitiveCall
from kintsugi.domains import alfworld as alf
from kintsugi.domains.alfworld import env as alf_env
from kintsugi.domains.alfworld.data import find_data_root
from kintsugi.domains.alfworld.errors import DomainError

HEAT_GAME = "valid_seen/pick_heat_then_place_in_recep-Apple-None-DiningTable-26/trial_T20190907_060234_011675"

# three command sequences sharing prefixes: the cache must replay, diverge, and come back
SCRIPTS = [
    ["go to diningtable_2", "take apple_1 from diningtable_2", "go to microwave_1", "heat apple_1 with microwave_1", "go to diningtable_1", "move apple_1 to diningtable_1"],
    ["go to diningtable_2", "take apple_2 from diningtable_2", "look", "go to fridge_1", "open fridge_1"],
    ["go to diningtable_2", "take apple_1 from diningtable_2", "go to fridge_1", "cool apple_1 with fridge_1", "inventory"],
    ["go to diningtable_2", "take apple_1 from diningtable_2", "go to microwave_1", "heat apple_1 with microwave_1", "go to diningtable_1", "move apple_1 to diningtable_1"],
]


def _spec() -> EpisodeSpec:
    try:
        find_data_root()
    except DomainError as exc:
        pytest.skip(f"no ALFWorld data: {exc}")
    pytest.importorskip("textworld")
    pytest.importorskip("alfworld")
    specs = [s for s in alf.DOMAIN().episodes("valid_seen") if s.episode_id == HEAT_GAME]
    assert specs, HEAT_GAME
    return specs[0]


def _play(spec, script) -> list:
    env = alf.DOMAIN().make_env(spec)
    try:
        obs = env.reset()
        out = [(obs.text, obs.facts, list(env.admissible))]
        for cmd in script:
            r = env.execute((PrimitiveCall("command", (cmd,)),))
            out.append((r.observation.text, r.observation.facts, r.reward, r.done, r.success, r.invalid, r.feedback, list(env.admissible)))
            if r.done:
                break
        return out
    finally:
        env.close()


def test_cached_episodes_are_the_fresh_ones(monkeypatch):
    spec = _spec()
    alf_env.clear_game_cache()
    monkeypatch.setenv(alf_env.CACHE_ENV, "0")
    fresh = [_play(spec, s) for s in SCRIPTS[:3]]
    assert fresh[0][-1][4] and not fresh[1][-1][4]  # the first script wins, the second does not
    monkeypatch.setenv(alf_env.CACHE_ENV, "1")
    cached = [_play(spec, s) for s in SCRIPTS]
    assert cached[:3] == fresh
    assert cached[3] == fresh[0]
    from textworld.envs.pddl import textgen

    import fast_downward

    assert textgen._kintsugi_memo  # the cached pass parsed each grammar text once (memoise_text_grammar)
    assert fast_downward._kintsugi_memo  # and translated the game's PDDL once (memoise_translation)
    (game,) = alf_env._GAMES.values()
    # one load, and the fourth episode was replayed from the record: no engine step, no reset
    assert game.resets == 3  # the first reset, then the two divergences (script 2 at step 2, script 3 at step 3)
    assert game.played == 6 + (1 + 4) + (2 + 3)
    played = game.played
    assert _play(spec, SCRIPTS[2]) == fresh[2] and game.played == played
    alf_env.clear_game_cache()
    assert not alf_env._GAMES


def test_cache_is_keyed_by_file_contents(tmp_path, monkeypatch):
    spec = _spec()
    monkeypatch.setenv(alf_env.CACHE_ENV, "1")
    alf_env.clear_game_cache()
    copy = tmp_path / "json_2.1.1" / "valid_seen" / "pick_heat_then_place_in_recep-Apple-None-DiningTable-26" / "trial_T1" / "game.tw-pddl"
    copy.parent.mkdir(parents=True)
    copy.write_bytes(Path(spec.params["gamefile"]).read_bytes())
    other = EpisodeSpec(spec.domain, spec.bank, "copy", spec.horizon, spec.family, None, {**spec.params, "gamefile": str(copy)})
    assert _play(other, SCRIPTS[0][:2]) == _play(spec, SCRIPTS[0][:2])
    copy.write_text('{"grammar": ""}', encoding="utf-8")  # the same path, a broken game now
    with pytest.raises(DomainError, match="lacks pddl_domain"):
        alf.DOMAIN().make_env(other).reset()
    alf_env.clear_game_cache()
