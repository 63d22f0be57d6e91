"""Property testing for KBs: hypothesis strategies, assertions and a pytest fixture.

Strategies
  :func:`states` (kb)    states drawn from the KB's S0 signatures and declared domains
  :func:`kbdiffs` (kb)   well-formed KBDiffs over the operation vocabulary, valid and invalid
  :func:`kbs` ()         small random KBs (:class:`GeneratedKB`)

Assertions
  :func:`assert_decides` (kb, state, action)      the decision on one state
  :func:`assert_never` (kb, states, predicate)     a property over many states, shrunk on failure
  :func:`check_type_preservation` (kb, diff)       gate proposition (1)
  :func:`check_gate` (kb_path, diff, verifier, ledger, states=...)   propositions (2) and (3)

Fixtures (pytest plugin, registered by installing kintsugi): ``kintsugi_kb``, ``kb_loader``.
See docs/TESTING.md for a worked example.
"""

from __future__ import annotations

from .diffs import INVALID_KINDS, kbdiffs
from .helpers import assert_decides, assert_never, check_gate, check_type_preservation, decisions_on, describe, engine_of
from .kbinfo import GeneratedKB, checked_of, declared_domains
from .strategies import kbs, states

__all__ = [
    "GeneratedKB", "INVALID_KINDS", "assert_decides", "assert_never", "check_gate", "check_type_preservation",
    "checked_of", "declared_domains", "decisions_on", "describe", "engine_of", "kbdiffs", "kbs", "states",
]
