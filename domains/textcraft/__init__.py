"""TextCraft (Minecraft crafting in text) adapter; the registry reads :data:`DOMAIN`.

Banks and splits: :mod:`.domain`; the deterministic game and its S0 facts: :mod:`.env`
(observation text -> raw facts in :mod:`.tokenizer`); the recursive-crafter peer: :mod:`.baseline`.
"""

from .domain import TextCraftDomain
from .env import S0_CONTRACT, TextCraftEnv, catalog

DOMAIN = TextCraftDomain

__all__ = ["DOMAIN", "S0_CONTRACT", "TextCraftDomain", "TextCraftEnv", "catalog"]
