"""The kitchen example domain: pure Python, seeded, fast (see :mod:`.world`)."""

from __future__ import annotations

import re
from typing import Any, Mapping

from kintsugi.domain import BankOptions, Domain, EpisodeSpec, Observation, PrimitiveCall, Split, StepResult, repo_kb
from kintsugi.errors import DomainError

from .world import OPENABLE, RECEPTACLES, KitchenWorld

HORIZON = 30
BANK_RE = re.compile(r"seed:(\d+)-(\d+)\Z")
BANKS = {"dev": (0, 59), "heldout": (1000, 1059), "smoke": (0, 5)}
#: seeds from here on are held out (the ``heldout`` bank and any seed range reaching it)
HELDOUT_FROM = 1000



class KitchenEnv:
    def __init__(self, spec: EpisodeSpec):
        self.spec = spec
        self.world: KitchenWorld | None = None

    def reset(self) -> Observation:
        self.world = KitchenWorld(int(self.spec.seed or 0))
        facts = tuple(self.world.initial_facts())
        return Observation(facts, f"Your task: {self.world.kind} a {self.world.target_type} -> {self.world.destination}")

    def execute(self, calls: tuple[PrimitiveCall, ...]) -> StepResult:
        if self.world is None:
            raise DomainError("execute() before reset()")
        facts: list[tuple] = []
        text = []
        invalid = False
        for call in calls:
            if call.name != "command" or len(call.args) != 1:
                raise DomainError(f"the kitchen adapter has only primitive command(str); got {call.render()}")
            new, msg = self.world.step(str(call.args[0]))
            invalid = invalid or ("nothing_happens",) in new
            facts += new
            text.append(msg)
        won = self.world.won()
        return StepResult(Observation(tuple(facts), " ".join(text)), float(won), won, won, invalid, " ".join(text))

    def ground_truth(self) -> list[tuple[str, tuple, bool]]:
        """The world's own state as ``(pred, args_prefix, truth)`` items, for the ablation
        query readout (:mod:`kintsugi.readouts`); the policy never sees it."""
        w = self.world
        if w is None:
            return []
        out: list[tuple[str, tuple, bool]] = [("at", (r,), w.at == r) for r in sorted(RECEPTACLES)]
        out += [("held", (o,), w.holding == o) for o in sorted(w.obj_type)]
        out.append(("hands_free", (), w.holding is None))
        out.append(("goal", (w.kind, w.target_type, w.destination), True))
        if w.at is not None and RECEPTACLES[w.at] in OPENABLE:
            out.append(("is_open", (w.at,), w.at not in w.closed))
        if w.holding is not None and w.kind != "place":
            out.append(("processed", (w.holding,), w.holding in (w.hot if w.kind == "heat" else w.clean)))
        return out

    def close(self) -> None:
        self.world = None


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


DOMAIN = KitchenDomain
