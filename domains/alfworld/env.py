"""One ALFWorld episode behind the kintsugi :class:`~kintsugi.domain.Env` protocol.

The game is loaded the way ALFWorld's own text environment loads it
(``textworld.gym.register_games`` with ``AlfredDemangler(shuffle=False)`` and
``AlfredInfos``), but the TextWorld engine is asked for ``won`` only under the S0
contract ``text``, and for ``won`` and ``admissible_commands`` under
``text+admissible`` (plus ``extras=["gamefile"]`` in both, which AlfredInfos fills
in and which never reaches the policy). The policy therefore cannot see facts,
the PDDL problem, policy commands, the walkthrough or an expert plan.

The single primitive is ``command(str)``: the KB renders a text command over
normalised names (``"take apple_1 from countertop_1"``); the env maps it back
to the game's exact admissible command (``"take apple 1 from countertop 1"``)
with a per-episode name map built from observed text. Under ``text`` there is no
command list: the command is rendered in the game's grammar, and the game's own
feedback ("Nothing happens.") is what marks it invalid.
"""

from __future__ import annotations

import contextlib
import copy
import io
import sys
import time
from pathlib import Path
from typing import Any

from kintsugi.domain import EpisodeSpec, Observation, PrimitiveCall, RawFact, StepResult, as_raw_facts, normalize_name

from .data import check_game_file
from .errors import DomainError
from .tokenizer import NameMap, Tokenizer, command_key, parse_command

#: The S0 contracts: the observation text alone, or the text and TextWorld's admissible commands.
S0_TEXT = "text"
S0_ADMISSIBLE = "text+admissible"
S0_CONTRACTS = (S0_TEXT, S0_ADMISSIBLE)
DEFAULT_S0 = S0_ADMISSIBLE

#: What the policy's TextWorld env requests under each S0 contract (and nothing else).
POLICY_INFOS_BY_S0: dict[str, dict[str, Any]] = {
    S0_TEXT: {"won": True, "extras": ["gamefile"]},
    S0_ADMISSIBLE: {"won": True, "admissible_commands": True, "extras": ["gamefile"]},
}
POLICY_INFOS: dict[str, Any] = POLICY_INFOS_BY_S0[S0_ADMISSIBLE]
#: EnvInfos fields that would leak the answer; the policy env must request none of them.
PRIVILEGED_INFOS = ("facts", "policy_commands", "walkthrough", "game", "extras:walkthrough", "extras:expert_plan")

PRIMITIVE = "command"

_FALLBACK_TEMPLATES = {
    "go": "go to {0}",
    "open": "open {0}",
    "close": "close {0}",
    "take": "take {0} from {1}",
    "put": "move {0} to {1}",
    "heat": "heat {0} with {1}",
    "cool": "cool {0} with {1}",
    "clean": "clean {0} with {1}",
    "slice": "slice {0} with {1}",
    "examine": "examine {0}",
    "use": "use {0}",
    "look": "look",
    "inventory": "inventory",
    "help": "help",
}


@contextlib.contextmanager
def preserve_argv():
    """fast_downward's translator (run by TextWorld's PDDL engine on reset) overwrites ``sys.argv``."""
    saved = list(sys.argv)
    try:
        yield
    finally:
        sys.argv[:] = saved


def import_textworld():
    """textworld, textworld.gym and alfworld's two wrappers, or a DomainError saying how to install them."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import textworld
            import textworld.gym
            from alfworld.agents.environment.alfred_tw_env import AlfredDemangler, AlfredInfos
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise DomainError(
            f"the ALFWorld adapter needs textworld and alfworld ({exc}); "
            "install them with: pip install 'kintsugi[alfworld]' (alfworld==0.4.2 textworld==1.7.0)"
        ) from exc
    return textworld, textworld.gym, AlfredDemangler, AlfredInfos


def check_s0(s0: str | None) -> str:
    """The S0 contract name (``None`` is the default), or a DomainError naming the choices."""
    if s0 is None:
        return DEFAULT_S0
    if s0 not in S0_CONTRACTS:
        raise DomainError(f"unknown ALFWorld S0 contract {s0!r}; choose one of: {', '.join(S0_CONTRACTS)}")
    return s0


def policy_request_infos(s0: str | None = None):
    """The ``textworld.EnvInfos`` of the policy env under an S0 contract (see :data:`POLICY_INFOS_BY_S0`)."""
    textworld, _, _, _ = import_textworld()
    infos = POLICY_INFOS_BY_S0[check_s0(s0)]
    return textworld.EnvInfos(**{k: (list(v) if isinstance(v, list) else v) for k, v in infos.items()})


def load_game(gamefile: str | Path, request_infos, horizon: int, extra_wrappers: tuple = ()):
    """A TextWorld gym env for one ALFWorld game; broken files raise :class:`DomainError`."""
    path = Path(gamefile)
    if not path.is_file():
        raise DomainError(f"ALFWorld game {path} does not exist")
    check_game_file(path)
    textworld, tw_gym, AlfredDemangler, AlfredInfos = import_textworld()
    wrappers = [AlfredDemangler(shuffle=False), AlfredInfos, *extra_wrappers]
    try:
        env_id = tw_gym.register_games([str(path)], request_infos, max_episode_steps=horizon, wrappers=wrappers)
        return tw_gym.make(env_id)
    except Exception as exc:  # noqa: BLE001 - textworld raises many kinds
        raise DomainError(f"ALFWorld game {path} could not be registered with TextWorld: {exc}") from exc


#: Set to ``0`` to play every episode on a freshly loaded game (no :class:`GameCache`).
CACHE_ENV = "KINTSUGI_ALFWORLD_CACHE"
#: Trie nodes kept per game, and games kept per process (least recently used dropped first).
CACHE_NODES = 50_000
CACHE_GAMES = 64


def _infos_copy(infos: dict[str, Any]) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, list) else v) for k, v in infos.items()}


class _Node:
    __slots__ = ("reply", "children")

    def __init__(self, reply):
        self.reply = reply  # reset: (obs, infos); step: (obs, score, done, infos)
        self.children: dict[str, _Node] = {}


class GameCache:
    """One loaded ALFWorld game, replayed for many episodes within one process.

    A TextWorld-PDDL game is deterministic: what ``reset`` and ``step`` return depends only
    on the commands sent since the reset (the grammar always takes the first applicable
    production, fast-downward's state is the game's own copy of the library). So the
    replies are kept in a trie keyed by the command sequence: an episode that sends
    commands already seen from the reset gets the recorded replies without touching the
    engine, and only a new command is played, on one live env per game that is brought to
    the episode's position first (reset and the episode's earlier commands replayed, unless
    it is already there). Loading the game (parsing the PDDL and the grammar) happens once.
    Replies are copied out, so callers cannot change the record.
    """

    def __init__(self, gamefile: str, request_infos, horizon: int):
        self.gamefile, self.request_infos, self.horizon = gamefile, request_infos, horizon
        self._live = None
        self._live_path: list[str] | None = None  # commands the live env got since its reset
        self._root: _Node | None = None
        self.nodes = 0
        self.played = 0  # engine steps (replayed ones included)
        self.resets = 0  # engine resets

    def _env(self):
        if self._live is None:
            self._live = load_game(self.gamefile, self.request_infos, self.horizon)
        return self._live

    def _reset_live(self):
        env = self._env()
        with preserve_argv():
            obs, infos = env.reset()
        self.resets += 1
        self._live_path = []
        return obs, infos

    def root(self):
        if self._root is None:
            obs, infos = self._reset_live()
            self._root = _Node((obs, _infos_copy(infos)))
            self.nodes += 1
        return self._root

    def play(self, node: _Node, path: list[str], command: str) -> _Node:
        """The child of ``node`` (reached by ``path``) for ``command``, played if new."""
        child = node.children.get(command)
        if child is not None:
            return child
        env = self._env()
        if self._live_path != path:
            self._reset_live()
            for cmd in path:
                with preserve_argv():
                    env.step(cmd)
                self.played += 1
                self._live_path.append(cmd)
        with preserve_argv():
            obs, score, done, infos = env.step(command)
        self.played += 1
        self._live_path.append(command)
        child = _Node((obs, score, done, _infos_copy(infos)))
        if self.nodes < CACHE_NODES:
            node.children[command] = child
            self.nodes += 1
        return child

    def close(self) -> None:
        if self._live is not None:
            with contextlib.suppress(Exception):
                self._live.close()
        self._live, self._live_path = None, None


class CachedGame:
    """One episode's view of a :class:`GameCache`: ``reset``/``step``/``close`` like the gym env."""

    def __init__(self, cache: GameCache):
        self.cache = cache
        self.request_infos = cache.request_infos
        self._node: _Node | None = None
        self._path: list[str] = []

    def reset(self):
        self._node = self.cache.root()
        self._path = []
        obs, infos = self._node.reply
        return obs, _infos_copy(infos)

    def step(self, command: str):
        if self._node is None:
            raise DomainError("step() before reset()")
        self._node = self.cache.play(self._node, self._path, command)
        self._path.append(command)
        obs, score, done, infos = self._node.reply
        return obs, score, done, _infos_copy(infos)

    def close(self) -> None:  # the live env stays with its cache
        self._node = None


_GAMES: dict[tuple, GameCache] = {}


class _MemoRule:
    """``textworld.logic.Rule`` as the game-text grammar uses it (``parse_conjunctive_query``), memoised."""

    def __init__(self, rule_class):
        self._rule_class = rule_class
        self._memo: dict[str, Any] = {}

    def parse_conjunctive_query(self, expr: str):
        if not cache_enabled():
            return self._rule_class.parse_conjunctive_query(expr)
        got = self._memo.get(expr)
        if got is None:
            got = self._memo[expr] = self._rule_class.parse_conjunctive_query(expr)
        return copy.deepcopy(got)

    def __getattr__(self, name: str):
        return getattr(self._rule_class, name)


def memoise_text_grammar() -> None:
    """Parse each text of TextWorld's game-text grammar once per process.

    Every step re-derives the command text of every applicable action and the feedback,
    and each derivation parses its template string (and the conditions of the grammar's
    productions) with a PEG parser: most of a step's time. A parse depends on the string
    alone, so it is kept and a deep copy handed out (the derivation sets each symbol's
    context). Idempotent; with ``KINTSUGI_ALFWORLD_CACHE=0`` every parse is done again."""
    try:
        from textworld.envs.pddl import textgen
    except ImportError:  # pragma: no cover - depends on the installation
        return
    if getattr(textgen, "_kintsugi_memo", False):
        return
    parse = textgen._parse_and_convert
    memo: dict[tuple, Any] = {}

    def parse_memo(*args, **kwargs):
        if not cache_enabled() or kwargs.get("trace") or len(args) != 1 or not isinstance(args[0], str):
            return parse(*args, **kwargs)
        return copy.deepcopy(_memo_get(memo, (args[0], tuple(sorted(kwargs.items()))), lambda: parse(*args, **kwargs)))

    textgen._parse_and_convert = parse_memo
    textgen.Rule = _MemoRule(textgen.Rule)
    textgen._kintsugi_memo = True


def _memo_get(memo: dict, key, compute, cap: int | None = None):
    """``memo[key]``, computed once (the memo is emptied first when it holds ``cap`` entries)."""
    got = memo.get(key)
    if got is None:
        if cap is not None and len(memo) >= cap:
            memo.clear()
        got = memo[key] = compute()
    return got


def memoise_translation() -> None:
    """Translate each (PDDL domain, problem) to fast-downward's SAS once per process.

    TextWorld's PDDL engine translates the game's problem twice on every load and every
    reset (``fast_downward.pddl2sas``, plain and optimised): most of the time of a game's
    first episode, and of every reset the game cache does at a divergence. The translation
    depends on its arguments alone; the task object it returns is only read (the engine's
    own copy of the library is loaded from the SAS text each time). Idempotent; with
    ``KINTSUGI_ALFWORLD_CACHE=0`` every translation is done again."""
    try:
        import fast_downward
    except ImportError:  # pragma: no cover - depends on the installation
        return
    if getattr(fast_downward, "_kintsugi_memo", False):
        return
    translate = fast_downward.pddl2sas
    memo: dict[tuple, Any] = {}

    def pddl2sas_memo(domain, problem, verbose=False, optimize=False):
        if not cache_enabled() or verbose:
            return translate(domain, problem, verbose=verbose, optimize=optimize)
        return _memo_get(memo, (domain, problem, bool(optimize)), lambda: translate(domain, problem, verbose=verbose, optimize=optimize), cap=4 * CACHE_GAMES)

    fast_downward.pddl2sas = pddl2sas_memo
    fast_downward._kintsugi_memo = True


def cache_enabled() -> bool:
    import os

    return os.environ.get(CACHE_ENV, "1") not in ("0", "false", "no", "")


def clear_game_cache() -> None:
    """Close every cached game of this process."""
    for cache in _GAMES.values():
        cache.close()
    _GAMES.clear()


def cached_game(gamefile: str | Path, request_infos, horizon: int) -> CachedGame:
    """An episode's game: from the process's :class:`GameCache` of this file (its path, size
    and modification time), these requested infos and this horizon; loaded on first use."""
    path = Path(gamefile)
    if not path.is_file():
        raise DomainError(f"ALFWorld game {path} does not exist")
    st = path.stat()
    wanted = tuple((name, repr(getattr(request_infos, name, None))) for name in getattr(request_infos, "__slots__", ()))
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size, wanted or repr(request_infos), int(horizon))
    cache = _GAMES.pop(key, None)
    if cache is None:
        check_game_file(path)
        cache = GameCache(str(path), request_infos, horizon)
        cache._env()  # load now: a broken game fails here, before it is kept
        while len(_GAMES) >= CACHE_GAMES:
            _GAMES.pop(next(iter(_GAMES))).close()
    _GAMES[key] = cache  # most recently used last
    return CachedGame(cache)


def open_game(gamefile: str | Path, request_infos, horizon: int):
    """The gym-like game of one episode: cached (:func:`cached_game`) unless ``KINTSUGI_ALFWORLD_CACHE=0``."""
    if cache_enabled():
        memoise_text_grammar()
        memoise_translation()
        return cached_game(gamefile, request_infos, horizon)
    return load_game(gamefile, request_infos, horizon)


class AlfworldEnv:
    """A fresh environment for one ALFWorld episode (see the module docstring)."""

    def __init__(self, spec: EpisodeSpec):
        self.spec = spec
        gamefile = spec.params.get("gamefile") if spec.params else None
        if not gamefile:
            raise DomainError(f"episode {spec.episode_id} has no 'gamefile' parameter")
        self.gamefile = str(gamefile)
        self.horizon = int(spec.horizon)
        self.s0 = check_s0(spec.params.get("s0"))
        self.request_infos = policy_request_infos(self.s0)
        self._env = None
        self.names = NameMap()
        self.tokenizer = Tokenizer(self.names)
        self.task_facts: tuple[RawFact, ...] = ()
        self.admissible: list[str] = []
        self._adm_index: dict[tuple, list[str]] = {}
        self.steps = 0
        self.score = 0.0
        self.done = False
        self.won = False
        self.invalid_count = 0
        self.last: StepResult | None = None
        self.last_infos: dict[str, Any] = {}
        self.log: list[tuple[str, str]] = []
        self.load_s = 0.0

    # -- Env protocol -------------------------------------------------------
    def reset(self) -> Observation:
        t0 = time.perf_counter()
        if self._env is None:
            self._env = open_game(self.gamefile, self.request_infos, self.horizon)
        try:
            with preserve_argv():
                obs, infos = self._env.reset()
        except DomainError:
            raise
        except Exception as exc:  # noqa: BLE001 - the PDDL engine raises many kinds
            raise DomainError(f"ALFWorld game {self.gamefile} could not be loaded: {type(exc).__name__}: {exc}") from exc
        self.load_s = time.perf_counter() - t0
        self.names = NameMap()
        self.tokenizer = Tokenizer(self.names)
        self.task_facts = tuple(self.tokenizer.task(obs))
        self.steps = 0
        self.score = 0.0
        self.done = False
        self.won = bool(infos.get("won", False))
        self.invalid_count = 0
        self.log = []
        self.last = None
        return self._observe(obs, infos)

    def execute(self, calls: tuple[PrimitiveCall, ...]) -> StepResult:
        if not calls:
            raise DomainError("execute() needs at least one primitive call")
        result: StepResult | None = None
        reward = 0.0
        invalid = False
        for call in calls:
            result = self._execute_one(call)
            reward += result.reward
            invalid = invalid or result.invalid
            if result.done:
                break
        assert result is not None
        return StepResult(result.observation, reward, result.done, result.success, invalid, result.feedback)

    def close(self) -> None:
        if self._env is not None:
            with contextlib.suppress(Exception):
                self._env.close()
            self._env = None

    # -- helpers ------------------------------------------------------------
    def game_command(self, cmd: str) -> tuple[str, bool]:
        """The exact game text for a KB command and whether it is admissible now."""
        key = command_key(cmd)
        if key is not None and key in self._adm_index:
            options = self._adm_index[key]
            first = cmd.strip().split()[0].lower() if cmd.strip() else ""
            for option in options:
                if option.split()[0] == first:
                    return option, True
            return options[0], True
        parsed = parse_command(cmd)
        if parsed is not None:
            verb, args = parsed
            template = "put {0} in {1}" if verb == "put" and cmd.strip().lower().startswith("put") else _FALLBACK_TEMPLATES[verb]
            return template.format(*(self._game_name(a) for a in args)), False
        return " ".join(self._game_name(tok) for tok in cmd.split()), False

    def _game_name(self, text: str) -> str:
        ident = normalize_name(text)
        # a name not seen yet: game names are words and a number ("apple 1"), never underscores
        return self.names.game_name(ident) if ident in self.names.names else text.replace("_", " ")

    def _execute_one(self, call: PrimitiveCall) -> StepResult:
        if call.name != PRIMITIVE or len(call.args) != 1 or not isinstance(call.args[0], str):
            raise DomainError(f"ALFWorld has one primitive, command(str); got {call.render()}")
        if self._env is None:
            raise DomainError("execute() before reset()")
        if self.done:
            assert self.last is not None
            return StepResult(self.last.observation, 0.0, True, self.won, True, "the episode is over")
        text, admissible = self.game_command(call.args[0])
        with preserve_argv():
            obs, score, done, infos = self._env.step(text)
        self.steps += 1
        reward = float(score) - self.score
        self.score = float(score)
        self.won = bool(infos.get("won", False))
        self.done = bool(done) or self.won or self.steps >= self.horizon
        self.log.append((text, obs))
        observation = self._observe(obs, infos)
        rejected = obs.strip().startswith("Nothing happens")
        # under text+admissible a command off the list is invalid; under text only the game's feedback says so
        invalid = rejected or (not admissible and self.s0 == S0_ADMISSIBLE)
        self.invalid_count += int(invalid)
        self.last = StepResult(observation, reward, self.done, self.won, invalid, obs)
        return self.last

    def _observe(self, obs: str, infos: dict[str, Any]) -> Observation:
        self.last_infos = dict(infos)
        self.admissible = list(infos.get("admissible_commands") or []) if self.s0 == S0_ADMISSIBLE else []
        facts: list[RawFact] = list(self.task_facts)
        facts.extend(self.tokenizer.observation(obs))
        if self.s0 == S0_ADMISSIBLE:
            facts.extend(self.tokenizer.admissible(self.admissible))
        self._adm_index = {}
        for cmd in self.admissible:
            key = command_key(cmd)
            if key is not None:
                self._adm_index.setdefault(key, []).append(cmd)
        observation = Observation(as_raw_facts(facts), obs)
        if self.last is None and self.steps == 0:
            self.last = StepResult(observation, 0.0, False, self.won, False, obs)
        return observation
