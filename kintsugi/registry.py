"""Find environment adapters by name.

The engine never imports a domain statically: ``get_domain("textcraft")`` imports
``kintsugi.domains.textcraft`` (or a module registered under the ``kintsugi.domains``
entry-point group by a third-party package) and instantiates its ``DOMAIN`` class.
"""

from __future__ import annotations

import importlib
from importlib import metadata

from .domain import Domain
from .errors import DomainError

BUILTIN_DOMAINS = {
    "kitchen": "kintsugi.domains.kitchen",
    "textcraft": "kintsugi.domains.textcraft",
    "alfworld": "kintsugi.domains.alfworld",
    "metaworld": "kintsugi.domains.metaworld",
    "robosuite": "kintsugi.domains.robosuite",
    "cover": "kintsugi.domains.predicators.cover",
    "pybullet_cover": "kintsugi.domains.predicators.pybullet_cover",
    "blocks": "kintsugi.domains.predicators.blocks",
    "painting": "kintsugi.domains.predicators.painting",
}


def domain_names() -> list[str]:
    names = set(BUILTIN_DOMAINS)
    names |= {ep.name for ep in metadata.entry_points(group="kintsugi.domains")}
    return sorted(names)


def get_domain(name: str) -> Domain:
    module_name = BUILTIN_DOMAINS.get(name)
    if module_name is None:
        eps = [ep for ep in metadata.entry_points(group="kintsugi.domains") if ep.name == name]
        if not eps:
            raise DomainError(f"unknown domain {name!r} (known: {', '.join(domain_names())})")
        module_name = eps[0].value
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        extra = {"textcraft": "textcraft", "alfworld": "alfworld", "cover": "predicators", "pybullet_cover": "predicators"}.get(name)
        hint = f"; install it with: pip install -e '.[{extra}]'" if extra else ""
        raise DomainError(f"domain {name!r} cannot be loaded: {e}{hint}") from None
    cls = getattr(module, "DOMAIN", None)
    if cls is None:
        raise DomainError(f"module {module_name} defines no DOMAIN class")
    return cls()
