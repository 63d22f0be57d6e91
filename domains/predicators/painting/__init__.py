"""Predicators ``painting``, re-implemented from upstream's specification and checked
against the golden fixtures (tests/test_painting.py). Rules: :mod:`.world`; family model:
:mod:`.env`. KB policy: ``kb/predicators/painting/painting.kb``."""

from ..common import PredicatorsDomain
from .env import HORIZON, PaintingModel


class PaintingDomain(PredicatorsDomain):
    name = "painting"
    model = PaintingModel()
    horizon = HORIZON
    kb_path = ("predicators", "painting", "painting.kb")


DOMAIN = PaintingDomain

__all__ = ["DOMAIN", "HORIZON", "PaintingDomain", "PaintingModel"]
