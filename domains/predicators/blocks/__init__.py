"""Predicators ``blocks``, re-implemented from upstream's specification and checked against
the golden fixtures (tests/test_blocks.py). Banks: :mod:`.domain`; family model (types,
predicates, primitives): :mod:`.env`; rules: :mod:`.world`. KB policy:
``kb/predicators/blocks/blocks.kb``."""

from .domain import BlocksDomain
from .env import HORIZON, BlocksModel

DOMAIN = BlocksDomain

__all__ = ["DOMAIN", "HORIZON", "BlocksDomain", "BlocksModel"]
