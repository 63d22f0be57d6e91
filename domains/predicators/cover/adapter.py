"""The cover domain: banks ``test`` (seeds 0-9 x 50), ``seed:S``/``seed:A-B``, ``train``
(upstream's training tasks); horizon 100; success = every goal atom holds (Python
predicates of :mod:`.predicates`); default KB ``kb/predicators/cover/cover.kb``."""

from __future__ import annotations

from ..common import PredicatorsDomain
from .env import CoverModel

HORIZON = 100


class CoverDomain(PredicatorsDomain):
    name = "cover"
    model = CoverModel()
    horizon = HORIZON
    kb_path = ("predicators", "cover", "cover.kb")


DOMAIN = CoverDomain
