"""Environment drift: the world changes, the KB does not, and no inverse edit exists.

A drift is a wrapped domain registered under a new name (``kitchen~homes3``) for this
process only, so the verifier and the runner use it like any other domain.

* kitchen: objects are put in other places than the world (and the KB's priors) assume:
  each object type gets a seeded new list of homes;
* metaworld: the controller's xyz action is scaled by a factor (a weaker or stronger arm);

TextCraft and ALFWorld drift are not implemented (see benchmarks/RESULTS.md).
"""

from __future__ import annotations

import random
import sys
import types

from kintsugi import registry
from kintsugi.registry import get_domain

KITCHEN_DRIFTS = ("homes1", "homes2", "homes3", "homes4", "homes5", "homes6")
METAWORLD_DRIFTS = ("scale0.5", "scale0.7", "scale1.6", "scale2.5")
DRIFTS = {"kitchen": KITCHEN_DRIFTS, "metaworld": METAWORLD_DRIFTS}


def _kitchen_homes(name: str) -> dict:
    from kintsugi.domains.kitchen import world

    rng = random.Random(f"kitchen-drift-{name}")
    places = [r for r in world.RECEPTACLES if r not in ("microwave_1", "sink_1")]
    return {t: tuple(rng.sample(places, 2)) for t in world.OBJECT_TYPES}


def _kitchen_domain(base_name: str, drift: str):
    from kintsugi.domains.kitchen import KitchenDomain, KitchenEnv, world

    homes = _kitchen_homes(drift)

    class DriftEnv(KitchenEnv):
        def reset(self):
            saved = world.HOMES
            world.HOMES = homes
            try:
                return super().reset()
            finally:
                world.HOMES = saved

    class DriftDomain(KitchenDomain):
        name = f"{base_name}~{drift}"

        def make_env(self, spec):
            return DriftEnv(spec)

    return DriftDomain


def _metaworld_domain(base_name: str, drift: str):
    import numpy as np

    from kintsugi.domains.metaworld import DOMAIN as Base

    factor = float(drift.removeprefix("scale"))
    base = Base()

    class DriftDomain(Base):
        name = f"{base_name}~{drift}"

        def make_env(self, spec):
            env = base.make_env(spec)
            inner = env.controller.action

            def scaled(calls, pos):
                a = np.array(inner(calls, pos), dtype=float)
                a[:3] = np.clip(a[:3] * factor, -1.0, 1.0)
                return a

            env.controller.action = scaled
            return env

    return DriftDomain


def register(domain: str, drift: str) -> str:
    """Register the drifted domain for this process; returns its name."""
    if drift not in DRIFTS.get(domain, ()):
        raise ValueError(f"no drift {drift!r} for {domain} (drifts: {', '.join(DRIFTS.get(domain, ())) or 'none'})")
    name = f"{domain}~{drift}"
    if name in registry.BUILTIN_DOMAINS:
        return name
    get_domain(domain)  # the base domain must load
    cls = {"kitchen": _kitchen_domain, "metaworld": _metaworld_domain}[domain](domain, drift)
    mod = types.ModuleType(f"_kintsugi_drift_{domain}_{drift.replace('.', '_')}")
    mod.DOMAIN = cls
    sys.modules[mod.__name__] = mod
    registry.BUILTIN_DOMAINS[name] = mod.__name__
    return name
