"""RoboSuite (15 single-arm tasks) adapter: object-centric S0 facts, orientation-aware skills, scripted baseline.

The policy sees the observation dict as named integer facts (millimetres, degrees) plus
the task name (:mod:`.observation`), and acts through a few continuous controllers over
robosuite's BASIC composite controller (:mod:`.skills`). Success is the environment's own
``_check_success()``. Banks and seed splits: :mod:`.domain`, :mod:`.tasks`.
"""

from .domain import RoboSuiteDomain
from .tasks import HORIZON, SINGLE_ARM, TASKS

DOMAIN = RoboSuiteDomain

__all__ = ["DOMAIN", "HORIZON", "SINGLE_ARM", "TASKS", "RoboSuiteDomain"]
