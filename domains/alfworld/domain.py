"""The ALFWorld domain: banks of real ALFWorld text games, found by name through the registry."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from kintsugi.domain import BankOptions, Domain, EpisodeSpec, Split, repo_kb

from .data import (
    FAMILIES,
    SPLIT_DOCS,
    bank_paths,
    episode_id_of,
    family_of,
    find_data_root,
    list_splits,
)
from .env import DEFAULT_S0, S0_ADMISSIBLE, S0_CONTRACTS, S0_TEXT, check_s0
from .errors import DomainError

HORIZON = 50


class AlfworldDomain(Domain):
    """ALFWorld (TextWorld) household tasks; success is the game's own ``won``."""

    name = "alfworld"

    def __init__(self, data_root: str | Path | None = None):
        self._explicit_root = data_root

    # data root is looked up lazily so that importing the domain never fails
    def data_root(self) -> Path:
        return find_data_root(self._explicit_root)

    def banks(self) -> Mapping[str, str]:
        out: dict[str, str] = {}
        try:
            root = self.data_root()
        except DomainError:
            root = None
        if root is not None:
            for split in list_splits(root):
                out[split] = SPLIT_DOCS.get(split, f"ALFWorld split {split}") + f" ({root}/json_2.1.1/{split})"
        out["PATH[,PATH...]"] = "game files (game.tw-pddl) or folders of games, comma-separated"
        out["@FILE / FILE"] = "a text file listing game files or folders, one a line (# comments)"
        return out

    #: the split folders whose games are held out (valid_unseen is the paper's headline bank)
    HELDOUT_SPLITS = ("valid_unseen",)

    def splits(self) -> Mapping[str, Split]:
        out = {name: Split(name, "heldout" if name in self.HELDOUT_SPLITS else ("train" if name == "train" else "dev"), doc) for name, doc in SPLIT_DOCS.items()}
        out["other"] = Split("other", "dev", "games outside the json_2.1.1/<split>/ layout")
        return out

    def split_of(self, bank: str, options: BankOptions = BankOptions()) -> str:
        """The split folder of the bank's games (``json_2.1.1/<split>/...``); held-out wins in a mix."""
        found = set()
        for spec in self.episodes(bank):
            parts = Path(str(spec.params.get("gamefile", ""))).parts
            names = [p for p in parts if p in SPLIT_DOCS]
            found.add(names[-1] if names else "other")
        for name in (*self.HELDOUT_SPLITS, *sorted(found)):
            if name in found:
                return name
        return "other"

    def episodes(self, bank: str, **options: Any) -> list[EpisodeSpec]:
        """Episodes of a bank in a fixed (path-sorted) order.

        Options: ``horizon`` (default 50), ``families`` (iterable or comma-separated
        task types to keep), ``limit`` (first N after filtering), ``s0`` (the S0
        contract the episodes are played under: ``text`` or ``text+admissible``,
        the default).
        """
        if not bank or not bank.strip():
            raise DomainError("empty ALFWorld bank name")
        s0 = check_s0(options.get("s0"))
        bank_text = bank.strip()
        if bank_text.startswith("@"):
            bank_text = bank_text[1:]
        root: Path | None
        try:
            root = self.data_root()
        except DomainError:
            root = None
        looks_like_split = "," not in bank_text and "/" not in bank_text and not Path(bank_text).exists()
        if looks_like_split and root is None:
            self.data_root()  # raises the clear "data not found" error
        paths = bank_paths(bank_text, root)
        horizon = int(options.get("horizon", HORIZON))
        families = options.get("families")
        if isinstance(families, str):
            families = [f.strip() for f in families.split(",") if f.strip()]
        keep = set(families) if families else None
        specs: list[EpisodeSpec] = []
        seen: set[str] = set()
        for path in paths:
            path = path.resolve()
            family = family_of(path)
            if keep is not None and family not in keep:
                continue
            episode_id = episode_id_of(path, root)
            if episode_id in seen:
                continue
            seen.add(episode_id)
            specs.append(
                EpisodeSpec(
                    domain=self.name,
                    bank=bank,
                    episode_id=episode_id,
                    horizon=horizon,
                    family=family,
                    seed=None,
                    params={"gamefile": str(path), "s0": s0},
                )
            )
        limit = options.get("limit")
        if limit is not None:
            specs = specs[: int(limit)]
        return specs

    def make_env(self, spec: EpisodeSpec):
        from .env import AlfworldEnv

        return AlfworldEnv(spec)

    #: the root KB and the S0 contract file of each S0 contract
    KB_BY_S0 = {S0_ADMISSIBLE: "alfworld.kb", S0_TEXT: "alfworld_text.kb"}
    CONTRACT_BY_S0 = {S0_ADMISSIBLE: "contract.kb", S0_TEXT: "contract_text.kb"}

    def default_kb(self, s0: str | None = None) -> str | None:
        """The KB of an S0 contract: ``alfworld.kb`` (text+admissible, the default) or ``alfworld_text.kb``."""
        return repo_kb("alfworld", self.KB_BY_S0[check_s0(s0)])

    def contract_kb(self, s0: str | None = None) -> str:
        """Path of an S0 contract (``source``/``raw``/``primitive`` declarations)."""
        return str(Path(__file__).resolve().parent / self.CONTRACT_BY_S0[check_s0(s0)])

    def baselines(self) -> Mapping[str, Any]:
        from .baseline import run_baseline

        return {"handcoded_expert_privileged": run_baseline}


__all__ = ["AlfworldDomain", "DEFAULT_S0", "FAMILIES", "HORIZON", "S0_CONTRACTS"]
