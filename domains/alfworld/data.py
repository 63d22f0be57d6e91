"""Where ALFWorld games live, and which games a bank holds.

Data root: ``$ALFWORLD_DATA`` (the folder that holds ``json_2.1.1``, as the
alfworld package uses it), else ``shared/data/alfworld`` found by walking up
from the current directory and from this file. Games are laid out as
``json_2.1.1/<split>/<task-dir>/<trial>/game.tw-pddl`` where ``<task-dir>`` is
``<task_type>-<Object>-<MRecep>-<Parent or Toggle>-<scene>``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from .errors import DomainError

JSON_DIR = "json_2.1.1"
GAME_FILE = "game.tw-pddl"
ENV_VAR = "ALFWORLD_DATA"

#: The six task families of ALFWorld's text benchmark (alfworld's TASK_TYPES 1..6).
FAMILIES = (
    "pick_and_place_simple",
    "look_at_obj_in_light",
    "pick_clean_then_place_in_recep",
    "pick_heat_then_place_in_recep",
    "pick_cool_then_place_in_recep",
    "pick_two_obj_and_place",
)

SPLIT_DOCS = {
    "train": "ALFWorld training games",
    "valid_seen": "in-distribution validation games (140)",
    "valid_train": "200 training-scene games (AgentGym's ALFWorld test set)",
    "valid_unseen": "out-of-distribution validation games (134, the paper's headline bank)",
}


@dataclass(frozen=True)
class TaskDir:
    """The fields of an ALFRED task folder name."""

    task_type: str
    object_target: str
    mrecep_target: str
    parent_or_toggle: str
    scene: str

    @property
    def family(self) -> str:
        return self.task_type


def parse_task_dir(name: str) -> TaskDir:
    """``"pick_heat_then_place_in_recep-Apple-None-DiningTable-26"`` -> its fields."""
    parts = name.split("-")
    if len(parts) < 5:
        raise DomainError(f"ALFWorld task folder {name!r} is not named <type>-<object>-<mrecep>-<parent>-<scene>")
    task_type, obj, mrecep, parent = parts[:4]
    scene = "-".join(parts[4:])
    return TaskDir(task_type, obj, "" if mrecep == "None" else mrecep, "" if parent == "None" else parent, scene)


def family_of(game_path: str | Path) -> str:
    """Task family of a game from its folder name (``""`` when the path is not laid out as ALFWorld's)."""
    p = Path(game_path)
    task_dir = p.parent.parent.name if p.name == GAME_FILE else p.parent.name
    try:
        return parse_task_dir(task_dir).task_type
    except DomainError:
        return ""


def _ancestors(start: Path) -> list[Path]:
    start = start.resolve()
    return [start, *start.parents]


def find_data_root(explicit: str | Path | None = None, search_from: list[Path] | None = None) -> Path:
    """The folder holding ``json_2.1.1``. Raises :class:`DomainError` naming every place it looked.

    Order: ``explicit``; ``$ALFWORLD_DATA`` when it holds ``json_2.1.1`` (importing
    alfworld sets it to ``~/.cache/alfworld`` when unset, so an empty one is not
    an error by itself); ``shared/data/alfworld`` above the current directory
    and above this file (or above each of ``search_from``).
    """
    if explicit is not None:
        root = _as_root(Path(explicit))
        if root is not None:
            return root
        raise DomainError(
            f"ALFWorld data folder {explicit} has no {JSON_DIR}/ inside "
            f"(expected {explicit}/{JSON_DIR}/<split>/<task-dir>/<trial>/{GAME_FILE})"
        )
    tried: list[str] = []
    env = os.environ.get(ENV_VAR)
    if env:
        env_path = Path(os.path.expandvars(os.path.expanduser(env)))
        root = _as_root(env_path)
        if root is not None:
            return root
        tried.append(f"{ENV_VAR}={env}")
    starts = search_from if search_from is not None else [Path.cwd(), Path(__file__).parent]
    seen: set[Path] = set()
    for start in starts:
        for anc in _ancestors(Path(start)):
            cand = anc / "shared" / "data" / "alfworld"
            if cand in seen:
                continue
            seen.add(cand)
            root = _as_root(cand)
            if root is not None:
                return root
    shown = ", ".join(str(c) for c in list(seen)[:4])
    tried.append(f"shared/data/alfworld above {', '.join(str(s) for s in starts)} ({shown}{', ...' if len(seen) > 4 else ''})")
    raise DomainError(
        f"ALFWorld data not found: set {ENV_VAR} to the folder that holds {JSON_DIR}/ "
        f"(games at {JSON_DIR}/<split>/<task-dir>/<trial>/{GAME_FILE}); tried {'; '.join(tried)}"
    )


def _as_root(path: Path) -> Path | None:
    if (path / JSON_DIR).is_dir():
        return path
    if path.name == JSON_DIR and path.is_dir():
        return path.parent
    return None


def list_splits(root: Path) -> list[str]:
    base = root / JSON_DIR
    return sorted(p.name for p in base.iterdir() if p.is_dir()) if base.is_dir() else []


def games_under(folder: Path) -> list[Path]:
    """Every playable game file under ``folder``, sorted; skips what ALFWorld itself skips."""
    out = []
    for path in sorted(folder.rglob(GAME_FILE)):
        rel = str(path)
        if "movable" in rel or "Sliced" in rel:  # ALFWorld's text benchmark excludes these tasks
            continue
        out.append(path)
    return out


def split_games(root: Path, split: str) -> list[Path]:
    folder = root / JSON_DIR / split
    if not folder.is_dir():
        have = ", ".join(list_splits(root)) or "none"
        raise DomainError(f"ALFWorld split {split!r} not found under {root / JSON_DIR} (splits there: {have})")
    games = games_under(folder)
    if not games:
        raise DomainError(f"ALFWorld split {split!r} at {folder} holds no {GAME_FILE} files")
    return games


def bank_paths(bank: str, root: Path | None) -> list[Path]:
    """Game files of a bank: a split name, a game file, a folder, a file listing paths, or ``a,b,c``."""
    bank = bank.strip()
    if "," in bank:
        out: list[Path] = []
        for part in bank.split(","):
            if part.strip():
                out.extend(_paths_of(part.strip(), Path.cwd(), root))
        return out
    return _paths_of(bank, Path.cwd(), root)


def _paths_of(item: str, base: Path, root: Path | None) -> list[Path]:
    p = Path(os.path.expanduser(item))
    if not p.is_absolute():
        rel = p
        p = base / rel
        if not p.exists() and "/" in item:
            # a game or folder named relative to the data root (``valid_seen/<task-dir>/<trial>``,
            # the episode id) or to ``json_2.1.1``'s parent; a path under ``base`` wins
            p = _under_root(rel, root) or p
    if p.is_file() and p.name == GAME_FILE:
        return [p]
    if p.is_dir():
        games = games_under(p)
        if not games:
            raise DomainError(f"ALFWorld folder {p} holds no {GAME_FILE} files")
        return games
    if p.is_file():
        out = []
        for line in p.read_text(encoding="utf-8").splitlines():
            line = line.split("#", 1)[0].strip()
            if line:
                out.extend(_paths_of(line, p.parent, root))
        if not out:
            raise DomainError(f"game list {p} names no games")
        return out
    if "/" not in item and not item.endswith(GAME_FILE):
        if root is None:
            root = find_data_root()
        return split_games(root, item)
    raise DomainError(f"ALFWorld game {item} does not exist")


def _under_root(rel: Path, root: Path | None) -> Path | None:
    if root is None:
        try:
            root = find_data_root()
        except DomainError:
            return None
    for cand in (root / JSON_DIR / rel, root / rel):
        if cand.exists():
            return cand
    return None


def check_game_file(path: Path) -> None:
    """Raise :class:`DomainError` unless ``path`` is a readable ALFWorld TextWorld-PDDL game."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise DomainError(f"ALFWorld game {path} cannot be read: {exc}") from exc
    except ValueError as exc:
        raise DomainError(f"ALFWorld game {path} is not valid JSON ({exc}); the file is broken") from exc
    if not isinstance(data, dict):
        raise DomainError(f"ALFWorld game {path} is not a TextWorld-PDDL game (top level is not an object)")
    missing = [k for k in ("pddl_domain", "pddl_problem", "grammar") if not isinstance(data.get(k), str)]
    if missing:
        raise DomainError(f"ALFWorld game {path} lacks {', '.join(missing)}; not a TextWorld-PDDL game file")


def episode_id_of(path: Path, root: Path | None) -> str:
    """``valid_seen/<task-dir>/<trial>`` for games under the data root, else the last three path parts."""
    folder = path.parent
    if root is not None:
        try:
            return folder.resolve().relative_to((root / JSON_DIR).resolve()).as_posix()
        except ValueError:
            pass
    return "/".join(folder.parts[-3:])
