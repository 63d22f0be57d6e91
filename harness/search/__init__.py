"""The search editor: KB repairs from failure traces without an LLM (see :mod:`.editor`)."""

from .editor import SearchEditor, parse_spec

__all__ = ["SearchEditor", "parse_spec"]
