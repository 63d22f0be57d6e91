"""Predicators ``blocks``, re-implemented from upstream's specification and checked against
the golden fixtures (tests/test_blocks.py). Rules: :mod:`.world`; family model: :mod:`.env`.
KB policy: ``kb/predicators/blocks/blocks.kb``."""

from ..common import PredicatorsDomain
from .env import HORIZON, BlocksModel


class BlocksDomain(PredicatorsDomain):
    name = "blocks"
    model = BlocksModel()
    horizon = HORIZON
    kb_path = ("predicators", "blocks", "blocks.kb")


DOMAIN = BlocksDomain

__all__ = ["DOMAIN", "HORIZON", "BlocksDomain", "BlocksModel"]
