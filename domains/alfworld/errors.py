"""The adapter's error type: :class:`kintsugi.errors.DomainError` when the engine provides it."""

from __future__ import annotations

try:
    from kintsugi.errors import DomainError
except ImportError:  # pragma: no cover - only before kintsugi.errors exists

    class DomainError(Exception):  # type: ignore[no-redef]
        """Unknown bank, missing ALFWorld data, a broken game file (stand-in for kintsugi.errors.DomainError)."""

        exit_code = 5

__all__ = ["DomainError"]
