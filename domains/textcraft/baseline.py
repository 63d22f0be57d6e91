"""A scripted recursive crafter, written directly in Python, as a peer baseline.

It sees exactly what a KB policy sees: the S0 raw facts of the reset
observation (recipes, goal) and of every feedback line. It never looks at the
game's internals. To obtain ``qty`` of an item it

* uses what it believes it holds (belief updated from ``got``/``crafted`` feedback
  and the ingredients of the recipe it just used),
* otherwise crafts it with the cheapest recipe of the observation that makes it
  (cost = estimated number of commands), obtaining the ingredients recursively,
  the most expensive ingredient first, and rechecking them all before crafting,
* fetches an item that no recipe of the observation makes with ``get``; when the
  game answers ``fail_find`` for an ingredient (a tag such as ``planks``), it uses
  the cheapest of the ingredient's ``recipe_sub`` members instead (``oak_planks``)
  and the matching ``recipe_sub`` command; a member the game refuses
  (``fail_recipe``: ``white_wool`` is not of the ``wool`` kind) is not tried again.

``kintsugi run --domain textcraft --bank agenteval --baseline recursive_crafter`` runs it
beside the KB policy.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from kintsugi.domain import EpisodeSpec, PrimitiveCall

INF = 10**9


@dataclass
class _Recipe:
    rid: str
    out: str
    count: int
    inputs: list[tuple[str, int]]
    cmd: str
    subs: dict[tuple[str, str], str] = field(default_factory=dict)  # (ingredient, member) -> cmd


class _Budget(Exception):
    """The episode ended (horizon or success) while crafting."""


class RecursiveCrafter:
    def __init__(self, env: Any, facts: tuple) -> None:
        self.env = env
        self.recipes: dict[str, _Recipe] = {}
        self.goal: str | None = None
        ins: dict[str, list[tuple[str, int]]] = {}
        cmds: dict[str, str] = {}
        subs: list[tuple] = []
        for f in facts:
            if f[0] == "recipe":
                self.recipes[f[1]] = _Recipe(f[1], f[2], f[3], [], "")
            elif f[0] == "recipe_in":
                ins.setdefault(f[1], []).append((f[2], f[3]))
            elif f[0] == "recipe_cmd":
                cmds[f[1]] = f[2]
            elif f[0] == "recipe_sub":
                subs.append(f)
            elif f[0] == "goal":
                self.goal = f[1]
        for rid, r in self.recipes.items():
            r.inputs = sorted(ins.get(rid, []))
            r.cmd = cmds.get(rid, "")
        for _p, rid, ing, member, cmd in subs:
            if rid in self.recipes:
                self.recipes[rid].subs[(ing, member)] = cmd
        self.by_out: dict[str, list[_Recipe]] = {}
        for r in sorted(self.recipes.values(), key=lambda r: r.rid):
            self.by_out.setdefault(r.out, []).append(r)
        self.inv: dict[str, int] = {}
        self.steps = 0
        self.success = False
        self.done = False
        self._cost_memo: dict[tuple[str, int], int] = {}
        self.unfindable: set[str] = set()
        #: (ingredient, member) pairs the game refused in a craft command
        self.rejected: set[tuple[str, str]] = set()

    # ----------------------------------------------------------------- estimates
    def members(self, ing: str) -> list[str]:
        return sorted({m for r in self.recipes.values() for (i, m) in r.subs if i == ing})

    def cost(self, item: str, qty: int, stack: frozenset = frozenset()) -> int:
        """Estimated number of commands to obtain ``qty`` of ``item`` from nothing."""
        key = (item, qty)
        if key in self._cost_memo:
            return self._cost_memo[key]
        if item in stack:
            return INF
        if item in self.by_out:
            best = INF
            for r in self.by_out[item]:
                times = math.ceil(qty / r.count)
                c = times
                for ing, k in r.inputs:
                    c += min([self.cost(cand, k * times, stack | {item}) for cand in self.candidates(ing)] + [INF])
                best = min(best, c)
        elif item in self.unfindable:
            best = INF
        else:
            best = 1
        best = min(best, INF)
        if best < INF:  # an INF may come from a cycle through ``stack`` only
            self._cost_memo[key] = best
        return best

    def candidates(self, ing: str) -> list[str]:
        """The literal ingredient first; its lexical members once ``get`` failed for it."""
        if ing in self.by_out or ing not in self.unfindable:
            return [ing]
        return self.members(ing)

    # ----------------------------------------------------------------- acting
    def send(self, cmd: str) -> tuple:
        if self.done:
            raise _Budget
        result = self.env.execute((PrimitiveCall("command", (cmd,)),))
        self.steps += 1
        self.success = self.success or result.success
        self.done = result.done
        return result.observation.facts

    def acquire(self, item: str, qty: int, stack: frozenset = frozenset()) -> bool:
        have = self.inv.get(item, 0)
        if have >= qty:
            return True
        if item in stack:
            return False
        need = qty - have
        if item in self.by_out:
            for r in sorted(self.by_out[item], key=lambda r: (self._recipe_cost(r, need), r.rid)):
                if self.craft(r, math.ceil(need / r.count), stack | {item}) and self.inv.get(item, 0) >= qty:
                    return True
            return False
        if item in self.unfindable:
            return False
        facts = self.send(f"get {need} {item}")
        for f in facts:
            if f[0] == "got":
                self.inv[f[1]] = self.inv.get(f[1], 0) + f[2]
            elif f[0] == "fail_find":
                self.unfindable.add(f[1])
                self._cost_memo.clear()
        return self.inv.get(item, 0) >= qty

    def ing_cost(self, ing: str, qty: int) -> int:
        return min([self.cost(c, qty) for c in self.candidates(ing)] + [INF])

    def _recipe_cost(self, r: _Recipe, need: int) -> int:
        times = math.ceil(need / r.count)
        return times + sum(self.ing_cost(i, k * times) for i, k in r.inputs)

    def obtain(self, ing: str, qty: int, stack: frozenset) -> str | None:
        """Hold ``qty`` of the ingredient ``ing`` or of one of its members; returns which."""
        if self.inv.get(ing, 0) >= qty:
            return ing
        members = [m for m in self.members(ing) if (ing, m) not in self.rejected]
        if ing in self.unfindable:
            for m in members:
                if self.inv.get(m, 0) >= qty:
                    return m
        if ing in self.by_out or ing not in self.unfindable:
            if self.acquire(ing, qty, stack):
                return ing
        if ing in self.unfindable and ing not in self.by_out:
            for m in sorted(members, key=lambda m: (self.cost(m, qty), m)):
                if self.cost(m, qty) < INF and self.acquire(m, qty, stack):
                    return m
        return None

    def craft(self, r: _Recipe, times: int, stack: frozenset) -> bool:
        for _attempt in range(3):
            outcome = self._craft_once(r, times, stack)
            if outcome != "retry":
                return outcome == "ok"
        return False

    def _craft_once(self, r: _Recipe, times: int, stack: frozenset) -> str:
        chosen: dict[str, str] = {}
        # most expensive ingredient first: intermediates before the leaves they may consume
        order = sorted(r.inputs, key=lambda ik: (-self.ing_cost(ik[0], ik[1] * times), ik[0]))
        for _round in range(3):
            for ing, k in order:
                if ing in chosen:
                    ok = self.acquire(chosen[ing], k * times, stack)
                else:
                    got = self.obtain(ing, k * times, stack)
                    ok = got is not None
                    if ok:
                        chosen[ing] = got
                if not ok:
                    return "fail"
            if all(self.inv.get(chosen[i], 0) >= k * times for i, k in r.inputs):
                break
        else:
            return "fail"
        cmd = r.cmd
        subs = [(ing, chosen[ing]) for ing, _k in r.inputs if chosen[ing] != ing]
        for sub in subs:  # at most one tag per recipe in this game
            cmd = r.subs[sub]
        for _ in range(times):
            facts = self.send(cmd)
            crafted = [f for f in facts if f[0] == "crafted"]
            if not crafted:
                if subs and any(f[0] == "fail_recipe" for f in facts):
                    self.rejected.update(subs)  # that member is not of the tag's kind
                    return "retry"
                return "fail"
            for ing, k in r.inputs:
                self.inv[chosen[ing]] -= k
            for f in crafted:
                self.inv[f[1]] = self.inv.get(f[1], 0) + f[2]
        return "ok"

    def run(self) -> bool:
        if self.goal is None:
            return False
        try:
            self.acquire(self.goal, 1)
        except _Budget:
            pass
        return self.success


def run_baseline(spec: EpisodeSpec, make_env) -> dict:
    """Play one episode with the recursive crafter: ``{episode_id, family, success, steps, wall_s}``.

    ``make_env(spec)`` builds the environment; the domain passes its own (see
    ``TextCraftDomain.baselines``), so this module never imports the adapter.
    """
    t0 = time.perf_counter()
    env = make_env(spec)
    try:
        obs = env.reset()
        agent = RecursiveCrafter(env, obs.facts)
        success = agent.run()
        steps = agent.steps
    finally:
        env.close()
    return {
        "episode_id": spec.episode_id,
        "family": spec.family,
        "success": bool(success),
        "steps": steps,
        "wall_s": round(time.perf_counter() - t0, 4),
    }

