"""The pybullet_cover domain: cover's banks (``test``, ``seed:S``, ``train``) and tasks, with
the Panda's initial joints; horizon 1000; success = every goal atom holds in the observed
(float32) state; default KB ``kb/predicators/pybullet_cover/pybullet_cover.kb``."""

from __future__ import annotations

from ..base import PredicatorsDomain
from .env import PyBulletCoverEnv, PyBulletCoverModel

HORIZON = 1000


class PyBulletCoverDomain(PredicatorsDomain):
    name = "pybullet_cover"
    model = PyBulletCoverModel()
    horizon = HORIZON
    kb_path = ("predicators", "pybullet_cover", "pybullet_cover.kb")
    env_class = PyBulletCoverEnv


DOMAIN = PyBulletCoverDomain
