"""The kitchen environment: one seeded :class:`.world.KitchenWorld` per episode, its
observations as S0 raw facts (the contract is ``contract.kb`` beside this module).

The one primitive is ``command(str)``; a command that does nothing yields the fact
``nothing_happens`` and counts as an invalid action. Success is the world's own
``won()``.
"""

from __future__ import annotations

from kintsugi.domain import EpisodeSpec, Observation, PrimitiveCall, StepResult
from kintsugi.errors import DomainError

from .world import OPENABLE, RECEPTACLES, KitchenWorld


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
