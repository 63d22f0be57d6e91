"""Copies of the kitchen example KB for tests that edit a KB on disk, and the one-rule KB
that tests with a stub domain (one place, one ``go`` command) load.

The KB spans two folders (``kb/examples/kitchen*.kb`` includes the domain's S0 contract
``domains/kitchen/contract.kb`` by a relative path), so a copy keeps the repository layout.
"""

from __future__ import annotations

import shutil
import sys
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: every file the kitchen example KB reads, relative to the repository root
KITCHEN_KB_FILES = ("kb/examples/kitchen.kb", "kb/examples/kitchen_scaffold.kb", "domains/kitchen/contract.kb")


def copy_kitchen_kb(folder: Path) -> Path:
    """Copy the kitchen example KB (with the files it includes) under ``folder``; the copy of kitchen.kb."""
    for rel in KITCHEN_KB_FILES:
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, folder / rel)
    return folder / KITCHEN_KB_FILES[0]


def one_place_kb(name: str) -> str:
    """The text of a KB named ``name``: one raw fact ``at(place)``, one ``go`` operator over a
    ``command`` primitive, and one rule that goes wherever the agent is."""
    return f"""kb {name}.
type place.
raw at(place) "where the agent is".
primitive command(str).
skill GO(P: place) = command("go {{P}}").
operator go(P: place) pre at(P) skill GO(P).
rule Go priority 1 when at(P) do go(P).
"""


def register_stub_domain(monkeypatch, name: str, domain_class) -> None:
    """Register ``domain_class`` as the built-in domain ``name`` for this test (a module of its
    own in ``sys.modules``; forked workers inherit it)."""
    mod = types.ModuleType(f"kintsugi_test_{name}_domain")
    mod.DOMAIN = domain_class
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    from kintsugi import registry

    monkeypatch.setitem(registry.BUILTIN_DOMAINS, name, mod.__name__)
