"""TextCraft (Minecraft crafting in text) adapter; the registry reads :data:`DOMAIN`."""

from .adapter import S0_CONTRACT, TextCraftDomain, TextCraftEnv, catalog

DOMAIN = TextCraftDomain

__all__ = ["DOMAIN", "S0_CONTRACT", "TextCraftDomain", "TextCraftEnv", "catalog"]
