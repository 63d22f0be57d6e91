"""Predicators ``cover``, re-implemented from upstream's specification and checked against
the golden fixtures (tests/test_cover.py). Model: :mod:`.env`; tasks: :mod:`.tasks`;
predicates: :mod:`.predicates`; the primitive: :mod:`.skills`; banks: :mod:`.domain`."""

from .domain import HORIZON, CoverDomain
from .env import CoverModel

DOMAIN = CoverDomain

__all__ = ["DOMAIN", "HORIZON", "CoverDomain", "CoverModel"]
