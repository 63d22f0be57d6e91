"""A tiny kitchen: find an object, maybe heat or clean it, put it somewhere.

Pure Python and seeded, so whole banks run in well under a second. It is the
example world of ``kb/examples/kitchen.kb`` and the fast domain the verifier gate
is tested on. It is a small cousin of ALFWorld's text tasks, not a model of it.

Observation vocabulary (S0 raw facts):

* at reset: ``recep(R, RT)`` for every receptacle, ``task_line(K, OT, D)`` with
  K in {place, heat, clean}
* after ``go to R``: ``arrived(R)``; ``is_closed(R)`` when R is closed, otherwise
  ``sees(R, O, OT)`` for each object inside
* after ``open R``: ``opened(R)`` and the ``sees`` facts of its contents
* after ``take O from R``: ``holding(O, OT)``; ``put O on R``: ``placed(O, R)``;
  ``heat O with R``: ``heated(O)``; ``clean O with R``: ``cleaned(O)``
* any command that does nothing: ``nothing_happens``
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

RECEPTACLES = {
    "counter_1": "counter",
    "table_1": "table",
    "shelf_1": "shelf",
    "fridge_1": "fridge",
    "cabinet_1": "cabinet",
    "cabinet_2": "cabinet",
    "drawer_1": "drawer",
    "sink_1": "sink",
    "microwave_1": "microwave",
}
OPENABLE = {"fridge", "cabinet", "drawer", "microwave"}
OBJECT_TYPES = ("apple", "mug", "bread", "egg", "plate", "spoon")
#: where objects of a type are put when the world is generated (the KB has its own priors)
HOMES = {
    "apple": ("fridge_1", "counter_1", "table_1"),
    "egg": ("fridge_1", "counter_1"),
    "mug": ("cabinet_1", "cabinet_2", "shelf_1", "counter_1"),
    "plate": ("cabinet_1", "cabinet_2", "shelf_1", "table_1"),
    "bread": ("counter_1", "shelf_1", "table_1"),
    "spoon": ("drawer_1", "counter_1", "sink_1"),
}
DESTINATIONS = ("table_1", "counter_1", "shelf_1", "fridge_1")
KINDS = ("place", "heat", "clean")


@dataclass
class KitchenWorld:
    seed: int
    kind: str = ""
    target_type: str = ""
    destination: str = ""
    contents: dict[str, list[str]] = field(default_factory=dict)
    obj_type: dict[str, str] = field(default_factory=dict)
    closed: set[str] = field(default_factory=set)
    at: str | None = None
    holding: str | None = None
    hot: set[str] = field(default_factory=set)
    clean: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        rng = random.Random(self.seed)
        self.kind = KINDS[self.seed % len(KINDS)]
        self.target_type = rng.choice(OBJECT_TYPES)
        self.contents = {r: [] for r in RECEPTACLES}
        self.closed = {r for r, t in RECEPTACLES.items() if t in OPENABLE}
        types = [self.target_type] + rng.sample([t for t in OBJECT_TYPES if t != self.target_type], 3)
        for i, t in enumerate(types):
            name = f"{t}_{1 + (i if t == self.target_type else 0)}"
            if name in self.obj_type:
                name = f"{t}_{i + 2}"
            self.obj_type[name] = t
            self.contents[rng.choice(HOMES[t])].append(name)
        home = next(r for r, objs in self.contents.items() if any(self.obj_type[o] == self.target_type for o in objs))
        self.destination = rng.choice([d for d in DESTINATIONS if d != home])

    # ---------------------------------------------------------------- views
    def initial_facts(self) -> list[tuple]:
        facts = [("recep", r, t) for r, t in RECEPTACLES.items()]
        facts.append(("task_line", self.kind, self.target_type, self.destination))
        return facts

    def _visible(self, r: str) -> list[tuple]:
        if r in self.closed:
            return [("is_closed", r)]
        return [("sees", r, o, self.obj_type[o]) for o in sorted(self.contents[r])]

    # ---------------------------------------------------------------- actions
    def step(self, command: str) -> tuple[list[tuple], str]:
        words = command.split()
        nothing = ([("nothing_happens",)], "Nothing happens.")
        if len(words) == 3 and words[:2] == ["go", "to"] and words[2] in RECEPTACLES:
            self.at = words[2]
            return [("arrived", self.at)] + self._visible(self.at), f"You arrive at {self.at}."
        if len(words) == 2 and words[0] == "open" and words[1] == self.at and self.at in self.closed:
            self.closed.discard(self.at)
            return [("opened", self.at)] + self._visible(self.at), f"You open {self.at}."
        if len(words) == 4 and words[0] == "take" and words[2] == "from":
            o, r = words[1], words[3]
            if r == self.at and r not in self.closed and o in self.contents[r] and self.holding is None:
                self.contents[r].remove(o)
                self.holding = o
                return [("holding", o, self.obj_type[o])], f"You pick up {o}."
            return nothing
        if len(words) == 4 and words[0] == "put" and words[2] == "on":
            o, r = words[1], words[3]
            if o == self.holding and r == self.at and r not in self.closed:
                self.contents[r].append(o)
                self.holding = None
                return [("placed", o, r)], f"You put {o} on {r}."
            return nothing
        if len(words) == 4 and words[0] in ("heat", "clean") and words[2] == "with":
            o, r = words[1], words[3]
            tool = "microwave" if words[0] == "heat" else "sink"
            if o == self.holding and r == self.at and RECEPTACLES.get(r) == tool and r not in self.closed:
                (self.hot if words[0] == "heat" else self.clean).add(o)
                return [("heated" if words[0] == "heat" else "cleaned", o)], f"You {words[0]} {o}."
            return nothing
        return nothing

    def won(self) -> bool:
        for o in self.contents[self.destination]:
            if self.obj_type[o] != self.target_type:
                continue
            if self.kind == "heat" and o not in self.hot:
                continue
            if self.kind == "clean" and o not in self.clean:
                continue
            return True
        return False
