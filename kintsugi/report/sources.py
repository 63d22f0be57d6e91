"""KB entries as highlighted HTML (the report's KB section; proof nodes point into it)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pygments import highlight
from pygments.formatters import HtmlFormatter
from pygments.lexers import DiffLexer

from .. import ir
from ..lexer import KintsugiLexer

STYLE = "default"


@dataclass(frozen=True)
class EntrySource:
    """The source text of one KB entry, as written in its file."""

    key: str
    layer: str
    file: str
    line: int
    text: str

    def __post_init__(self) -> None:
        if not self.key or self.line < 0:
            raise ValueError(f"an entry source needs a key and a line, got {self.key!r}:{self.line}")

    def html(self) -> str:
        """Highlighted lines, each ``<span class="ln" data-l=N>`` (N is the line in the file)."""
        out = highlight_kb(self.text).split("\n")
        first = self.line or 1
        return "".join(f'<span class="ln" data-l="{first + i}"><i>{first + i}</i>{ln}</span>' for i, ln in enumerate(out))


def formatter() -> HtmlFormatter:
    return HtmlFormatter(nowrap=True, style=STYLE)


def highlight_kb(text: str) -> str:
    """KB text as HTML spans (Pygments classes); no trailing newline."""
    return highlight(text, KintsugiLexer(), formatter()).rstrip("\n")


def highlight_diff(text: str) -> str:
    return highlight(text, DiffLexer(), formatter()).rstrip("\n")


def style_css() -> str:
    return formatter().get_style_defs(".hl")


def entry_sources(kb: ir.KB) -> list[EntrySource]:
    """Every entry's text, cut from its file by its span (or the canonical DSL when the file is gone)."""
    files: dict[str, list[str] | None] = {}
    out = []
    for e in kb.entries:
        span = getattr(e, "span", None)
        text = None
        line = 0
        if span is not None and span.line:
            lines = files.get(span.file, ())
            if lines == ():
                lines = _read_lines(kb, span.file)
                files[span.file] = lines
            if lines:
                end = span.end_line or span.line
                text = "\n".join(lines[span.line - 1 : end])
                line = span.line
        if not text:
            text = e.header_dsl() + e.dsl()
        out.append(EntrySource(e.key, e.layer, span.file if span is not None and span.line else "(canonical text)", line, text))
    return out


def _read_lines(kb: ir.KB, name: str) -> list[str] | None:
    if name in kb.texts:
        return kb.texts[name].splitlines()
    try:
        return Path(name).read_text(encoding="utf-8").splitlines()
    except OSError:
        return None


def sources_data(sources: list[EntrySource]) -> list[list]:
    """The KB section as data, in KB order: ``[key, layer, file:line, highlighted html]`` (first entry of a key wins)."""
    seen: set[str] = set()
    out = []
    for s in sources:
        if s.key in seen:
            continue
        seen.add(s.key)
        out.append([s.key, s.layer, f"{s.file}:{s.line}" if s.line else s.file, s.html()])
    return out
