"""The painting domain: the family's banks (``test``, ``seed:S``, ``train``) over
:class:`.env.PaintingModel`; horizon 100; success = every goal atom holds (the Python
predicates of :mod:`.env`); default KB ``kb/predicators/painting/painting.kb``."""

from __future__ import annotations

from ..base import PredicatorsDomain
from .env import HORIZON, PaintingModel


class PaintingDomain(PredicatorsDomain):
    name = "painting"
    model = PaintingModel()
    horizon = HORIZON
    kb_path = ("predicators", "painting", "painting.kb")


DOMAIN = PaintingDomain
