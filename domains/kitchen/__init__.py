"""The kitchen example domain: pure Python, seeded, fast; the registry reads :data:`DOMAIN`.

Banks and splits: :mod:`.domain`; the environment adapter and its S0 facts: :mod:`.env`;
the simulated world: :mod:`.world`; the S0 contract: ``contract.kb``.
"""

from .domain import BANKS, HELDOUT_FROM, HORIZON, KitchenDomain
from .env import KitchenEnv

DOMAIN = KitchenDomain

__all__ = ["BANKS", "DOMAIN", "HELDOUT_FROM", "HORIZON", "KitchenDomain", "KitchenEnv"]
