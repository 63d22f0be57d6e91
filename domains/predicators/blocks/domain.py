"""The blocks domain: the family's banks (``test``, ``seed:S``, ``train``) over
:class:`.env.BlocksModel`; horizon 100; success = every goal atom holds (the Python
predicates of :mod:`.env`); default KB ``kb/predicators/blocks/blocks.kb``."""

from __future__ import annotations

from ..base import PredicatorsDomain
from .env import HORIZON, BlocksModel


class BlocksDomain(PredicatorsDomain):
    name = "blocks"
    model = BlocksModel()
    horizon = HORIZON
    kb_path = ("predicators", "blocks", "blocks.kb")


DOMAIN = BlocksDomain
