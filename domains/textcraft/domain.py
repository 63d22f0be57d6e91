"""TextCraft domain: banks of crafting goals, their splits and episodes.

Banks
-----
``agenteval``
    The 100 ids of AgentGym's AgentEval TextCraft test split
    (``shared/data/textcraft/agenteval_ids.json``). AgentGym maps ``textcraft_<k>``
    to ``catalog[k % len(catalog)]`` and resets with its default seed 42.
``all``
    Every catalog item, ``textcraft_0`` .. ``textcraft_543`` (the same id scheme).
``seed:A-B``
    The goals the package's own ``reset(seed)`` picks for seeds ``A..B`` (every item
    of depth >= 2, deepest first, ties in the order our tree lists them),
    played with that seed.

The catalog and the goals of ``reset(seed)`` come from the game (:mod:`.env`).

Episodes: ``family`` is ``depth<d>`` (the goal's minimum recipe depth), ``horizon``
40 actions (one action = one text command sent to the game).

Data: the id file is looked up in ``$KINTSUGI_SHARED_DATA/textcraft``, else in a
``shared/data/textcraft`` folder next to any ancestor of this module or of the
current directory (``../shared/data`` from the project root).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any, Mapping

from kintsugi.domain import BankOptions, Domain, EpisodeSpec, Split, repo_kb
from kintsugi.errors import DomainError

from .env import AGENTGYM_SEED, DEFAULT_HORIZON, DOMAIN_NAME, TextCraftEnv, _catalog, seed_goal

__all__ = ["ID_FILE", "TextCraftDomain", "find_shared_data", "load_agenteval_ids"]

ID_FILE = "agenteval_ids.json"

_SEED_BANK = re.compile(r"^seed:(\d+)(?:-(\d+))?$")
_ID = re.compile(r"^textcraft_(\d+)$")


# --------------------------------------------------------------------------- shared data


def find_shared_data(sub: str = "textcraft", starts: list[Path] | None = None) -> Path:
    """The ``shared/data/<sub>`` folder (see the module docstring for the search order).

    ``$KINTSUGI_SHARED_DATA``, when set, is authoritative: a missing ``<sub>`` there is
    an error, not a reason to look elsewhere.
    """
    env = os.environ.get("KINTSUGI_SHARED_DATA")
    if env:
        cand = Path(env).expanduser() / sub
        if cand.is_dir():
            return cand
        raise DomainError(f"textcraft: KINTSUGI_SHARED_DATA={env} has no {sub}/ folder")
    if starts is None:
        starts = [Path(__file__).resolve().parent, Path.cwd().resolve()]
    seen: set[Path] = set()
    for start in starts:
        for base in (start, *start.parents):
            if base in seen:
                continue
            seen.add(base)
            cand = base / "shared" / "data" / sub
            if cand.is_dir():
                return cand
    raise DomainError(
        f"textcraft: benchmark data folder shared/data/{sub} not found beside any parent of "
        + ", ".join(str(s) for s in starts)
        + f"; set KINTSUGI_SHARED_DATA to the folder that holds {sub}/{ID_FILE}"
    )


def load_agenteval_ids() -> list[str]:
    path = find_shared_data("textcraft") / ID_FILE
    try:
        ids = json.loads(path.read_text(encoding="utf-8"))["item_ids"]
    except FileNotFoundError as exc:
        raise DomainError(f"textcraft: {path} is missing") from exc
    except (ValueError, KeyError, TypeError) as exc:
        raise DomainError(f"textcraft: {path} is not a JSON object with an 'item_ids' list") from exc
    bad = [i for i in ids if not isinstance(i, str) or not _ID.match(i)]
    if bad:
        raise DomainError(f"textcraft: {path}: malformed ids {bad[:3]}")
    return list(ids)


# --------------------------------------------------------------------------- domain


class TextCraftDomain(Domain):
    name = DOMAIN_NAME

    def banks(self) -> Mapping[str, str]:
        return {
            "agenteval": "AgentGym AgentEval TextCraft test split: 100 goals, catalog[id % 544], seed 42",
            "all": "every catalog item (544 goals of depth >= 1, by depth then name), seed 42",
            "seed:A-B": "the goals the textcraft package's reset(seed) picks, seeds A..B inclusive",
        }

    def splits(self) -> Mapping[str, Split]:
        return {
            "seeds": Split("seeds", "dev", "goals drawn by the package's reset(seed) (banks seed:A-B)"),
            "test": Split("test", "heldout", "AgentGym's AgentEval test goals (bank agenteval; bank all contains them)"),
        }

    def split_of(self, bank: str, options: BankOptions = BankOptions()) -> str:
        self.episodes(bank)  # unknown banks fail here, with the usual message
        return "test" if bank in ("agenteval", "all") else "seeds"

    def _spec(self, bank: str, episode_id: str, goal: str, depth: int, seed: int, horizon: int, **extra: Any) -> EpisodeSpec:
        return EpisodeSpec(
            domain=DOMAIN_NAME,
            bank=bank,
            episode_id=episode_id,
            horizon=horizon,
            family=f"depth{depth}",
            seed=seed,
            params={"goal": goal, "depth": depth, **extra},
        )

    def episodes(self, bank: str, **options: Any) -> list[EpisodeSpec]:
        horizon = options.pop("horizon", DEFAULT_HORIZON)
        limit = options.pop("limit", None)
        if options:
            raise DomainError(f"textcraft: unknown episode options {sorted(options)}")
        if not isinstance(horizon, int) or horizon < 1:
            raise DomainError(f"textcraft: horizon must be a positive int, not {horizon!r}")
        specs: list[EpisodeSpec]
        if bank in ("agenteval", "all"):
            cat = _catalog()
            ids = load_agenteval_ids() if bank == "agenteval" else [f"textcraft_{k}" for k in range(len(cat))]
            specs = []
            for eid in ids:
                k = int(_ID.match(eid).group(1))
                goal, depth = cat[k % len(cat)]
                specs.append(self._spec(bank, eid, goal, depth, AGENTGYM_SEED, horizon, index=k % len(cat)))
        else:
            m = _SEED_BANK.match(bank)
            if not m:
                raise DomainError(
                    f"textcraft: unknown bank {bank!r}; banks are {', '.join(self.banks())}"
                )
            lo = int(m.group(1))
            hi = int(m.group(2)) if m.group(2) is not None else lo
            if hi < lo:
                raise DomainError(f"textcraft: empty seed range {bank!r} (A must be <= B)")
            specs = []
            for s in range(lo, hi + 1):
                goal, depth = seed_goal(s)
                specs.append(self._spec(bank, f"seed_{s}", goal, depth, s, horizon))
        if limit is not None:
            specs = specs[: int(limit)]
        return specs

    def make_env(self, spec: EpisodeSpec) -> TextCraftEnv:
        if spec.domain != DOMAIN_NAME:
            raise DomainError(f"textcraft: episode of domain {spec.domain!r}")
        return TextCraftEnv(spec)

    def default_kb(self) -> str | None:
        return repo_kb("textcraft", "textcraft.kb")

    def baselines(self) -> Mapping[str, Any]:
        from functools import partial

        from .baseline import run_baseline

        return {"recursive_crafter": partial(run_baseline, make_env=TextCraftEnv)}
