"""Copies of the kitchen example KB for tests that edit a KB on disk.

The KB spans two folders (``kb/examples/kitchen*.kb`` includes the domain's S0 contract
``domains/kitchen/contract.kb`` by a relative path), so a copy keeps the repository layout.
"""

from __future__ import annotations

import shutil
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
