"""The cover domain: banks ``test`` (seeds 0-9 x 50), ``seed:S``/``seed:A-B``, ``train``
(upstream's training tasks); horizon 100; success = every goal atom holds (Python
predicates of :mod:`.predicates`); default KB ``kb/predicators/cover/cover.kb``."""

from __future__ import annotations

from typing import Any, Mapping

from ..base import PredicatorsDomain
from .env import CoverModel

HORIZON = 100


class CoverDomain(PredicatorsDomain):
    name = "cover"
    model = CoverModel()
    horizon = HORIZON
    kb_path = ("predicators", "cover", "cover.kb")

    def baselines(self) -> Mapping[str, Any]:
        from functools import partial

        from .baseline import random_actions

        return {"random": partial(random_actions, make_env=self.make_env, scale=self.model.scale)}


DOMAIN = CoverDomain
