"""ALFWorld adapter: real ALFWorld text games (TextWorld PDDL engine) for kintsugi.

The policy sees only the observation text (with the task line and the game's
feedback) under the S0 contract ``text`` (raw facts declared in
``contract_text.kb``), and the text plus the admissible commands under
``text+admissible`` (``contract.kb``); its one primitive is ``command(str)``. The privileged hand-coded expert
baseline lives in :mod:`.baseline` and is never used by the policy adapter.
"""

from .domain import HORIZON, AlfworldDomain
from .data import FAMILIES

DOMAIN = AlfworldDomain

__all__ = ["DOMAIN", "AlfworldDomain", "FAMILIES", "HORIZON"]
