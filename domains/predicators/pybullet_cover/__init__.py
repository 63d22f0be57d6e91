"""Predicators ``pybullet_cover`` with the Franka Panda of ``pybullet_data`` in PyBullet
DIRECT mode and pybullet's own IK. Scene: :mod:`.sim`; controller: :mod:`.skills`; model
and environment: :mod:`.env`; banks: :mod:`.domain`. What differs from upstream: README.md."""

from .domain import HORIZON, PyBulletCoverDomain
from .env import PyBulletCoverEnv, PyBulletCoverModel

DOMAIN = PyBulletCoverDomain

__all__ = ["DOMAIN", "HORIZON", "PyBulletCoverDomain", "PyBulletCoverEnv", "PyBulletCoverModel"]
