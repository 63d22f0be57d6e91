"""Predicators ``painting``, re-implemented from upstream's specification and checked
against the golden fixtures (tests/test_painting.py). Banks: :mod:`.domain`; family model
(types, predicates, primitives): :mod:`.env`; rules: :mod:`.world`. KB policy:
``kb/predicators/painting/painting.kb``."""

from .domain import PaintingDomain
from .env import HORIZON, PaintingModel

DOMAIN = PaintingDomain

__all__ = ["DOMAIN", "HORIZON", "PaintingDomain", "PaintingModel"]
