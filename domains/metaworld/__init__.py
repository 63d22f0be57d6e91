"""MetaWorld (MT10/MT50) adapter: object-centric S0 facts, continuous skills, scripted baseline.

The policy sees the 39-dim observation as named, quantized integer-millimetre facts plus
the task name (:mod:`.observation`), and acts through a few continuous controllers whose
targets come from the KB (:mod:`.skills`). No simulator state beyond the observation
vector reaches the KB. Banks and seed splits: :mod:`.domain`, :mod:`.tasks`.
"""

from .domain import MetaWorldDomain
from .tasks import HORIZON, MT10, MT50

DOMAIN = MetaWorldDomain

__all__ = ["DOMAIN", "HORIZON", "MT10", "MT50", "MetaWorldDomain"]
