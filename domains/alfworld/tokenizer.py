"""The fixed lexical tokenizer of the ALFWorld adapter (layer S0).

It turns what a text agent sees at one step -- the observation text (with the
task line) and, under the S0 contract ``text+admissible``, the admissible
commands -- into raw facts. It is a small set of
sentence patterns taken from the game grammar ALFWorld ships; it does no
planning, keeps no state beyond a name map, and never looks at the game file.

Entity names ("alarmclock 1") become clingo identifiers (``alarmclock_1``) with
:func:`kintsugi.domain.normalize_name`; every named entity also gets
``obj_type(alarmclock_1, alarmclock)`` from its lexical name (the words before
the trailing number). The vocabulary is declared in ``contract_text.kb`` (text)
and ``contract.kb`` (text+admissible: the same plus the ``adm_*`` facts).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable

from kintsugi.domain import RawFact, normalize_name

# ---------------------------------------------------------------------------
# task line: one atom form per task family, two templates each (ALFWorld's
# goal templates); the longer, more specific templates are tried first.
# ---------------------------------------------------------------------------

_W = r"[a-z][a-z0-9 \-']*?"  # a lexical class name ("apple", "desklamp")

TASK_TEMPLATES: tuple[tuple[str, re.Pattern], ...] = (
    ("task_clean", re.compile(rf"^put a clean (?P<o>{_W}) in (?P<r>{_W})$")),
    ("task_clean", re.compile(rf"^clean some (?P<o>{_W}) and put it in (?P<r>{_W})$")),
    ("task_heat", re.compile(rf"^put a hot (?P<o>{_W}) in (?P<r>{_W})$")),
    ("task_heat", re.compile(rf"^heat some (?P<o>{_W}) and put it in (?P<r>{_W})$")),
    ("task_cool", re.compile(rf"^put a cool (?P<o>{_W}) in (?P<r>{_W})$")),
    ("task_cool", re.compile(rf"^cool some (?P<o>{_W}) and put it in (?P<r>{_W})$")),
    ("task_two", re.compile(rf"^put two (?P<o>{_W}) in (?P<r>{_W})$")),
    ("task_two", re.compile(rf"^find two (?P<o>{_W}) and put them in (?P<r>{_W})$")),
    ("task_look", re.compile(rf"^look at (?P<o>{_W}) under the (?P<r>{_W})$")),
    ("task_look", re.compile(rf"^examine the (?P<o>{_W}) with the (?P<r>{_W})$")),
    ("task_put", re.compile(rf"^put a (?P<o>{_W}) in (?P<r>{_W})$")),
    ("task_put", re.compile(rf"^put some (?P<o>{_W}) on (?P<r>{_W})$")),
)

TASK_LINE_RE = re.compile(r"Your task is to:\s*(?P<t>[^\n]*)")


def parse_task_line(line: str) -> list[RawFact]:
    """``"heat some apple and put it in diningtable."`` -> task_text + task_heat(apple, diningtable)."""
    text = " ".join(line.strip().split())
    body = text.rstrip(".").strip().lower()
    facts: list[RawFact] = [("task_text", text)]
    for pred, pattern in TASK_TEMPLATES:
        m = pattern.match(body)
        if m:
            facts.append((pred, normalize_name(m.group("o")), normalize_name(m.group("r"))))
            break
    return facts


def find_task_line(text: str) -> str | None:
    m = TASK_LINE_RE.search(text)
    return m.group("t").strip() if m else None


# ---------------------------------------------------------------------------
# entity names
# ---------------------------------------------------------------------------

_ARTICLE_RE = re.compile(r"^(?:a|an|the|some)\s+", re.I)
_LIST_SPLIT_RE = re.compile(r",\s*(?:and\s+)?|\s+and\s+")
_TRAILING_NUM_RE = re.compile(r"[\s_]+\d+$")


def entity_type(name: str) -> str:
    """Lexical class of an entity name: ``"alarmclock 1"`` -> ``alarmclock``."""
    return normalize_name(_TRAILING_NUM_RE.sub("", name.strip()) or name)


def split_list(text: str) -> list[str]:
    """``"a bowl 1, a cup 1, and a egg 1"`` -> ``["bowl 1", "cup 1", "egg 1"]``; ``"nothing"`` -> ``[]``."""
    text = text.strip().strip(".").strip()
    if not text or text.lower() == "nothing":
        return []
    out = []
    for part in _LIST_SPLIT_RE.split(text):
        part = _ARTICLE_RE.sub("", part.strip()).strip()
        if part:
            out.append(part)
    return out


# ---------------------------------------------------------------------------
# observation sentences
# ---------------------------------------------------------------------------

_N = r"[^.,:\n]+?"  # one entity name inside a sentence

# (pattern, handler name); each pattern is scanned over the whole text.
_OBS_PATTERNS: tuple[tuple[re.Pattern, str], ...] = (
    (re.compile(rf"You arrive at (?P<r>{_N})\."), "arrive"),
    (re.compile(rf"On the (?P<r>{_N}), you see (?P<l>[^.\n]*)\."), "on_list"),
    (re.compile(rf"The (?P<r>{_N}) is open\. In it, you see (?P<l>[^.\n]*)\."), "in_list"),
    (re.compile(rf"The (?P<r>{_N}) is closed\."), "closed"),
    (re.compile(rf"You open the (?P<r>{_N})\."), "opened"),
    (re.compile(rf"You close the (?P<r>{_N})\."), "closed"),
    (re.compile(rf"You pick up the (?P<o>{_N}) from the (?P<r>{_N})\."), "took"),
    (re.compile(rf"(?:^|\n|: )You pick up the (?P<o>{_N})\."), "picked"),
    (re.compile(rf"You move the (?P<o>{_N}) to the (?P<r>{_N})\."), "put"),
    (re.compile(rf"You put the (?P<o>{_N}) in(?:to)? the (?P<r>{_N})\."), "put"),
    (re.compile(rf"You heat the (?P<o>{_N}) using the (?P<r>{_N})\."), "heated"),
    (re.compile(rf"You cool the (?P<o>{_N}) using the (?P<r>{_N})\."), "cooled"),
    (re.compile(rf"You clean the (?P<o>{_N}) using the (?P<r>{_N})\."), "cleaned"),
    (re.compile(rf"You sliced the (?P<o>{_N}) with the (?P<r>{_N})\."), "sliced"),
    (re.compile(rf"You turn on the (?P<o>{_N})\."), "on"),
    (re.compile(rf"You turn off the (?P<o>{_N})\."), "off"),
    (re.compile(rf"You don't see any switch on the (?P<o>{_N})\."), "no_switch"),
    (re.compile(r"You are carrying: (?P<l>[^.\n]*)\."), "carrying"),
    (re.compile(r"You are not carrying anything\."), "hands_empty"),
    (re.compile(rf"This is a normal (?P<o>{_N})\. In it, you see (?P<l>[^.\n]*)\."), "obj_list"),
    (re.compile(rf"This is an? (?P<p>(?:(?:hot|cold|cool|clean|sliced)(?: and |\s))+)(?P<o>{_N})\."), "props"),
    (re.compile(rf"This (?P<o>{_N}) is (?P<s>on|off)\."), "switch_state"),
    (re.compile(rf"There's nothing special about (?P<o>{_N})\."), "plain"),
    (re.compile(rf"You are facing the (?P<l>[^.\n]*)\. Next to it, you see (?P<n>[^.\n]*)\."), "facing"),
    (re.compile(r"You are in the middle of a room\. Looking quickly around you, you see (?P<l>[^.\n]*)\."), "room"),
    (re.compile(r"Nothing happens\."), "nothing"),
)

_PROP_WORDS = {"hot": "hot", "cold": "cool", "cool": "cool", "clean": "clean", "sliced": "sliced"}
_LOC_RE = re.compile(r"^loc \d+$")


@dataclass
class NameMap:
    """Normalised identifier -> the game's own name, built from observed text (one per episode)."""

    names: dict[str, str] = field(default_factory=dict)
    collisions: set[str] = field(default_factory=set)

    def add(self, name: str) -> str:
        name = " ".join(name.split())
        ident = normalize_name(name)
        old = self.names.setdefault(ident, name)
        if old != name:
            self.collisions.add(ident)
        return ident

    def game_name(self, ident: str) -> str:
        return self.names.get(ident, ident)


class Tokenizer:
    """Observation text + admissible commands -> S0 raw facts (see ``contract.kb``)."""

    def __init__(self, names: NameMap | None = None):
        self.names = names if names is not None else NameMap()

    # -- entities -----------------------------------------------------------
    def _e(self, name: str, out: list[RawFact]) -> str:
        ident = self.names.add(name)
        out.append(("obj_type", ident, entity_type(name)))
        return ident

    # -- observation text ---------------------------------------------------
    def observation(self, text: str) -> list[RawFact]:
        out: list[RawFact] = []
        e = lambda n: self._e(n, out)  # noqa: E731
        for pattern, kind in _OBS_PATTERNS:
            for m in pattern.finditer(text):
                g = m.groupdict()
                if kind == "arrive":
                    if not _LOC_RE.match(g["r"].strip()):
                        out.append(("obs_at", e(g["r"])))
                elif kind in ("on_list", "in_list"):
                    r = e(g["r"])
                    if kind == "in_list":
                        out.append(("obs_open", r))
                    items = split_list(g["l"])
                    if not items:
                        out.append(("obs_empty", r))
                    for item in items:
                        out.append(("obs_see", r, e(item)))
                    if _arrived_by_loc(text):
                        out.append(("obs_at", r))
                elif kind == "closed":
                    out.append(("obs_closed", e(g["r"])))
                    if _arrived_by_loc(text):
                        out.append(("obs_at", e(g["r"])))
                elif kind == "opened":
                    out.append(("obs_open", e(g["r"])))
                elif kind == "took":
                    o, r = e(g["o"]), e(g["r"])
                    out.append(("obs_holding", o))
                    out.append(("obs_took", o, r))
                elif kind == "picked":
                    if " from the " not in g["o"]:
                        out.append(("obs_holding", e(g["o"])))
                elif kind == "put":
                    out.append(("obs_put", e(g["o"]), e(g["r"])))
                elif kind in ("heated", "cooled", "cleaned", "sliced"):
                    out.append((f"obs_{kind}", e(g["o"]), e(g["r"])))
                elif kind == "on":
                    out.append(("obs_on", e(g["o"])))
                elif kind == "off":
                    out.append(("obs_off", e(g["o"])))
                elif kind == "no_switch":
                    out.append(("obs_no_switch", e(g["o"])))
                elif kind == "carrying":
                    for item in split_list(g["l"]):
                        out.append(("obs_holding", e(item)))
                elif kind == "hands_empty":
                    out.append(("obs_hands_empty",))
                elif kind == "obj_list":
                    o = e(g["o"])
                    items = split_list(g["l"])
                    if not items:
                        out.append(("obs_empty", o))
                    for item in items:
                        out.append(("obs_see", o, e(item)))
                elif kind == "props":
                    o = e(g["o"])
                    for word in re.split(r"\s+and\s+|\s+", g["p"].strip()):
                        if word in _PROP_WORDS:
                            out.append(("obs_prop", o, _PROP_WORDS[word]))
                elif kind == "switch_state":
                    out.append((f"obs_{g['s']}", e(g["o"])))
                elif kind == "plain":
                    out.append(("obs_plain", e(g["o"])))
                elif kind == "facing":
                    for r in split_list(g["l"]):
                        out.append(("obs_facing", e(r)))
                    for o in split_list(g["n"]):
                        out.append(("obs_near", e(o)))
                elif kind == "room":
                    out.append(("obs_middle",))
                    for r in split_list(g["l"]):
                        out.append(("obs_recep", e(r)))
                elif kind == "nothing":
                    out.append(("obs_nothing",))
        return out

    # -- admissible commands --------------------------------------------------
    def admissible(self, commands: Iterable[str]) -> list[RawFact]:
        out: list[RawFact] = []
        for cmd in commands:
            parsed = parse_command(cmd)
            if parsed is None:
                out.append(("adm_other", " ".join(cmd.split())))
                continue
            verb, args = parsed
            out.append((f"adm_{verb}", *(self._e(a, out) for a in args)))
        return out

    def task(self, text: str) -> list[RawFact]:
        line = find_task_line(text)
        return parse_task_line(line) if line is not None else []


def _arrived_by_loc(text: str) -> bool:
    """Older ALFWorld text says ``You arrive at loc 12.``: the receptacle is named by the next sentence."""
    m = re.search(r"You arrive at (loc \d+)\.", text)
    return m is not None


# ---------------------------------------------------------------------------
# commands (admissible commands and the KB's own command strings)
# ---------------------------------------------------------------------------

_C = r"(.+?)"
COMMAND_PATTERNS: tuple[tuple[str, re.Pattern], ...] = (
    ("go", re.compile(rf"^go to {_C}$")),
    ("open", re.compile(rf"^open {_C}$")),
    ("close", re.compile(rf"^close {_C}$")),
    ("take", re.compile(rf"^take {_C} from {_C}$")),
    ("put", re.compile(rf"^move {_C} to {_C}$")),
    ("put", re.compile(rf"^put {_C} (?:in|into|on) {_C}$")),
    ("heat", re.compile(rf"^heat {_C} with {_C}$")),
    ("cool", re.compile(rf"^cool {_C} with {_C}$")),
    ("clean", re.compile(rf"^clean {_C} with {_C}$")),
    ("slice", re.compile(rf"^slice {_C} with {_C}$")),
    ("examine", re.compile(rf"^examine {_C}$")),
    ("use", re.compile(rf"^use {_C}$")),
    ("look", re.compile(r"^look$")),
    ("inventory", re.compile(r"^inventory$")),
    ("help", re.compile(r"^help$")),
)


def parse_command(cmd: str) -> tuple[str, tuple[str, ...]] | None:
    """``"take apple 1 from countertop 1"`` -> ``("take", ("apple 1", "countertop 1"))``."""
    text = " ".join(cmd.strip().split()).lower()
    for verb, pattern in COMMAND_PATTERNS:
        m = pattern.match(text)
        if m:
            return verb, tuple(g.strip() for g in m.groups())
    return None


def command_key(cmd: str) -> tuple[str, tuple[str, ...]] | None:
    """Canonical form of a command, equal for ``"go to countertop 1"`` and ``"go to countertop_1"``."""
    parsed = parse_command(cmd)
    if parsed is None:
        return None
    verb, args = parsed
    return verb, tuple(normalize_name(a) for a in args)
