"""The kitchen domain: banks of seeds, the dev/held-out split, episodes.

Banks ``dev`` (seeds 0-59), ``smoke`` (0-5), ``heldout`` (1000-1059) and ``seed:A-B``;
every seed from :data:`HELDOUT_FROM` up is held out, so a seed range reaching it belongs
to the ``heldout`` split. Horizon 30 commands; the family is the task kind.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

from kintsugi.domain import BankOptions, Domain, EpisodeSpec, Split, repo_kb
from kintsugi.errors import DomainError

from .env import KitchenEnv
from .world import KitchenWorld

HORIZON = 30
BANK_RE = re.compile(r"seed:(\d+)-(\d+)\Z")
BANKS = {"dev": (0, 59), "heldout": (1000, 1059), "smoke": (0, 5)}
#: seeds from here on are held out (the ``heldout`` bank and any seed range reaching it)
HELDOUT_FROM = 1000


class KitchenDomain(Domain):
    name = "kitchen"

    def banks(self) -> Mapping[str, str]:
        out = {k: f"seeds {a}-{b}" for k, (a, b) in BANKS.items()}
        out["seed:A-B"] = "seeds A..B inclusive"
        return out

    def splits(self) -> Mapping[str, Split]:
        return {
            "dev": Split("dev", "dev", f"seeds 0..{HELDOUT_FROM - 1} (banks dev, smoke, seed:A-B below {HELDOUT_FROM})"),
            "heldout": Split("heldout", "heldout", f"seeds {HELDOUT_FROM} and up (bank heldout)"),
        }

    def split_of(self, bank: str, options: BankOptions = BankOptions()) -> str:
        specs = self.episodes(bank)
        return "heldout" if any((s.seed or 0) >= HELDOUT_FROM for s in specs) else "dev"

    def episodes(self, bank: str, **options: Any) -> list[EpisodeSpec]:
        if bank in BANKS:
            lo, hi = BANKS[bank]
        else:
            m = BANK_RE.match(bank)
            if not m:
                raise DomainError(f"unknown kitchen bank {bank!r} (banks: {', '.join(self.banks())})")
            lo, hi = int(m.group(1)), int(m.group(2))
            if hi < lo:
                raise DomainError(f"empty seed range in {bank!r}")
        return [
            EpisodeSpec("kitchen", bank, f"kitchen-{s}", HORIZON, KitchenWorld(s).kind, s)
            for s in range(lo, hi + 1)
        ]

    def make_env(self, spec: EpisodeSpec) -> KitchenEnv:
        return KitchenEnv(spec)

    def default_kb(self) -> str | None:
        return repo_kb("examples", "kitchen.kb")
