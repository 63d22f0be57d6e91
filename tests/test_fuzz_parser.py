"""Fuzz the parser and the checker: garbage in, KintsugiError out — never anything else.

Inputs are random character and byte strings, token soups, and mutations (token
delete/insert/swap/duplicate/replace, character edits, line edits, truncation) of
real KB text (every ``kb/**/*.kb`` of the repo with its includes inlined, and a
built-in sample). ``parse_text`` + ``check`` may succeed or raise a
:class:`KintsugiError` subclass; every diagnostic must point at a file:line:col
inside the text. Texts that parse must also survive the formatter round trip, and
a KB the checker accepts must compile and ground in the engine without any error.

``KINTSUGI_FUZZ_N`` (default 3000) sets the number of seeded mutations;
``KINTSUGI_FUZZ_EXAMPLES`` (default 300) the number of hypothesis examples.
"""

from __future__ import annotations

import os
import random
import re
import time
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kintsugi import ir
from kintsugi.checker import check
from kintsugi.engine import Engine, State
from kintsugi.errors import KBError, KintsugiError
from kintsugi.syntax import format_module, kb_from_modules, parse_text

ROOT = Path(__file__).resolve().parents[1]
N_MUTATIONS = int(os.environ.get("KINTSUGI_FUZZ_N", "3000"))
N_EXAMPLES = int(os.environ.get("KINTSUGI_FUZZ_EXAMPLES", "300"))
FILE = "<fuzz>"
MAX_WINDOW = 1500  # characters: every syntax error re-parses the input, so inputs stay small

SAMPLE = r'''kb sample.
// a comment
/* a block
   comment */
source demo "a demo adapter".
type item.
type tool < item "a tool".
object hammer : tool.
raw got(item, int) "raw facts".
raw here(item).
primitive command(str).
threshold enough = 2 in [1, 5].
field have(item, int) {
  have(I, N) :- prev have(I, N), not touched(I).
  have(I, N + M) :- prev have(I, N), got(I, M).
}
ground touched(item) { touched(I) :- got(I, _). }
pred rich(item) { rich(I) :- have(I, N), N >= enough, N \ 2 = 0, -N < 0. }
pred total(int) { total(S) :- S = sum{ N, I : have(I, N) }, S > 0. }
relation recipe(item, str) { recipe(hammer, "craft hammer"). }
affordance heavy(item) { heavy(hammer). }
target over(item, int) { over(I, N * 2 / 3) :- have(I, N). }
skill CRAFT(C: str) = command("{C}").
skill LOOK = command("look"), command("inventory").
operator craft(I: item)
  pre recipe(I, C), not rich(I)
  eff have(I, 1)
  skill CRAFT(C).
operator look skill LOOK.
@prov("ledger:7f3a", "accepted", 3)
rule Craft priority 60 when here(I), not prev did(craft(I)) do craft(I).
rule Look priority -1 do look.
monitor stuck priority 90 when total(N), N >= 8 recover Look protect Craft.
monitor lost when true recover do look.
recovery Retry for stuck priority 85 when here(I), C = count{ J : here(J) }, C < 3 do craft(I).
task make(G: item) priority 50 when here(G)
  step gather : Craft until have(G, _)
  step build : do craft(G) until rich(G)
  done have(G, N), N > 2.
'''

TOKEN_RE = re.compile(
    r'"(?:[^"\\\n]|\\.)*"|//[^\n]*|/\*.*?\*/|:-|!=|<=|>=|[A-Za-z_][A-Za-z0-9_]*|\d+|[ \t]+|\n|.',
    re.S,
)
PUNCT = list(". , ( ) { } :- : = != < <= > >= + - * / \\ @ [ ] \" _ ; | # ' ?".split()) + ["\n", " ", "/*", "*/", "//"]
ODD_CHARS = ["\x00", "\r", "\x0c", "\x0b", "\u2028", "\x85", "\ufeff", "é", "λ", "𝔸", "\t", "\\", '"', "\U0010ffff"]


def _inline_includes(path: Path, seen: set[Path]) -> str:
    """The text of a KB file with its includes pasted in (each file once)."""
    path = path.resolve()
    if path in seen or not path.is_file():
        return ""
    seen.add(path)
    out = []
    for line in path.read_text(encoding="utf-8").splitlines(keepends=True):
        m = re.match(r'\s*include\s+"([^"]*)"\s*\.\s*$', line)
        if m:
            out.append(_inline_includes(path.parent / m.group(1), seen))
        elif re.match(r"\s*kb\s+\w+\s*\.\s*$", line) and seen and out:
            out.append("\n")  # an included file's header
        else:
            out.append(line)
    return "".join(out)


def seed_texts() -> list[str]:
    texts = [SAMPLE]
    for p in sorted(ROOT.glob("kb/**/*.kb")):
        try:
            texts.append(_inline_includes(p, set()))
        except (OSError, UnicodeDecodeError):
            continue
    return [t for t in texts if t.strip()]


SEEDS = seed_texts()
SEED_CHUNKS = []  # entries of every seed text (a chunk starts at a line that starts an entry)
_ENTRY_LINE = re.compile(r"^(@|kb |include |source |raw |primitive |field |ground |target |pred |relation |affordance |threshold |type |object |skill |operator |rule |monitor |recovery |task )", re.M)
for _t in SEEDS:
    _starts = [m.start() for m in _ENTRY_LINE.finditer(_t)] + [len(_t)]
    SEED_CHUNKS.append([_t[a:b] for a, b in zip(_starts, _starts[1:]) if _t[a:b].strip()] or [_t])
VOCAB = sorted(ir.KEYWORDS | set(PUNCT) | {"X", "Y", "_A", "foo", "0", "-3", "99999999999999999999", '"s"', "count", "sum", "min", "max", "{X}"})
for _t in SEEDS:
    VOCAB += sorted({tok for tok in TOKEN_RE.findall(_t) if tok.strip()})[:400]


# ------------------------------------------------------------------ the oracle


def run_one(text: str, stats: Counter) -> None:
    """parse + check ``text``; fail on anything but a well-located KintsugiError."""
    try:
        module = parse_text(text, FILE)
    except KintsugiError as e:
        _expected(text, e, stats)
        return
    except Exception as e:  # noqa: BLE001 - this is the point of the test
        raise AssertionError(f"parse_text raised {type(e).__name__}: {e}\ninput: {text!r}") from e
    # a text that parses survives the formatter: the same entries after format -> parse
    try:
        again = parse_text(format_module(module), FILE)
    except Exception as e:  # noqa: BLE001
        raise AssertionError(f"formatted text does not parse: {type(e).__name__}: {e}\ninput: {text!r}") from e
    assert again.entries == module.entries, f"format round trip changed the entries\ninput: {text!r}"
    try:
        kb = kb_from_modules([module])  # kb_from_text without parsing twice (includes are ignored)
        kb.texts[FILE] = text
        checked = check(kb)
        stats["ok"] += 1
    except KintsugiError as e:
        _expected(text, e, stats)
        return
    except Exception as e:  # noqa: BLE001
        raise AssertionError(f"check raised {type(e).__name__}: {e}\ninput: {text!r}") from e
    # a KB the checker accepts compiles, and clingo grounds it (no state: every fact absent)
    try:
        Engine(checked, cache_size=0).decide(State())
    except Exception as e:  # noqa: BLE001 - EngineError included: the checker should have refused
        raise AssertionError(f"a checked KB failed in the engine: {type(e).__name__}: {e}\ninput: {text!r}") from e


def _expected(text: str, e: KintsugiError, stats: Counter) -> None:
    stats[type(e).__name__] += 1
    if isinstance(e, KBError):
        _check_locations(text, e)


def _check_locations(text: str, e: KBError) -> None:
    lines = text.split("\n")
    for d in e.diagnostics:
        where = f"diagnostic {d.code} {d.message!r} at {d.span}\ninput: {text!r}"
        assert d.span is not None and d.span.file == FILE, where
        assert 1 <= d.span.line <= len(lines), where
        assert 1 <= d.span.column <= len(lines[d.span.line - 1]) + 1, where
    e.render()  # rendering the carets never fails


# ------------------------------------------------------------------ mutations


def mutate(text: str, rnd: random.Random) -> str:
    toks = TOKEN_RE.findall(text) or [""]
    for _ in range(rnd.choice([1, 1, 1, 2, 2, 3, 5])):
        op = rnd.randrange(12)
        i = rnd.randrange(len(toks)) if toks else 0
        if op == 0 and len(toks) > 1:
            del toks[i]
        elif op == 1:
            toks.insert(i, rnd.choice(VOCAB) if rnd.random() < 0.85 else rnd.choice(ODD_CHARS))
        elif op == 2 and len(toks) > 1:
            j = rnd.randrange(len(toks)) if rnd.random() < 0.5 else min(len(toks) - 1, i + 1)
            toks[i], toks[j] = toks[j], toks[i]
        elif op == 3:
            toks.insert(i, toks[i] if toks else "")
        elif op == 4 and toks:
            toks[i] = rnd.choice(VOCAB)
        elif op == 5:
            cut = rnd.randrange(len(text) + 1)
            text2 = "".join(toks)
            toks = TOKEN_RE.findall(text2[: min(cut, len(text2))]) or [""]
        elif op == 6:  # a character edit
            s = "".join(toks)
            k = rnd.randrange(len(s) + 1)
            s = s[:k] + rnd.choice(ODD_CHARS + list("().,{}:-_\"\\")) + s[k + (rnd.random() < 0.5):]
            toks = TOKEN_RE.findall(s) or [""]
        elif op == 7:  # line edits
            ls = "".join(toks).split("\n")
            a, b = rnd.randrange(len(ls)), rnd.randrange(len(ls))
            kind = rnd.randrange(3)
            if kind == 0:
                del ls[a]
            elif kind == 1:
                ls.insert(a, ls[b])
            else:
                ls[a], ls[b] = ls[b], ls[a]
            toks = TOKEN_RE.findall("\n".join(ls)) or [""]
        elif op == 8 and toks:  # case flips turn constants into variables and back
            t = toks[i]
            toks[i] = t[:1].swapcase() + t[1:]
        elif op == 9:  # paste an entry from another seed
            toks.insert(i, rnd.choice(rnd.choice(SEED_CHUNKS)))
        elif op == 10 and toks:  # numbers: huge, negative, zero
            toks.insert(i, rnd.choice(["0", "-0", "2147483648", "-2147483649", "10" * 30, "- 1"]))
        elif op == 11:
            toks.insert(i, rnd.choice(["(", ")", "{", "}", "\"", "/*", "*/"]) * rnd.randint(1, 4))
    return "".join(toks)


def window(rnd: random.Random) -> str:
    """Some consecutive entries of a seed (whole small files now and then)."""
    if rnd.random() < 0.1:  # the whole sample: mutations then reach the checker with full context
        return SAMPLE
    chunks = rnd.choice(SEED_CHUNKS)
    if len(chunks) <= 12 and rnd.random() < 0.2 and sum(map(len, chunks)) <= 3 * MAX_WINDOW:
        return "".join(chunks)
    n = rnd.choice([1, 1, 2, 3, 4, 6])
    a = rnd.randrange(len(chunks))
    out = chunks[a]
    for c in chunks[a + 1 : a + n]:
        if len(out) + len(c) > MAX_WINDOW:
            break
        out += c
    return out


# ------------------------------------------------------------------ tests


def test_seeds_are_handled():
    stats: Counter = Counter()
    for t in SEEDS:
        run_one(t, stats)
    for chunks in SEED_CHUNKS:
        for c in chunks[::5]:
            run_one(c, stats)
    print(f"\nfuzz seeds: {len(SEEDS)} texts and a fifth of their {sum(map(len, SEED_CHUNKS))} entries: {dict(stats)}")
    assert stats["ok"] >= 1


def test_seeded_mutations():
    rnd = random.Random(20261213)
    stats: Counter = Counter()
    started = time.perf_counter()
    for _ in range(N_MUTATIONS):
        run_one(mutate(window(rnd), rnd), stats)
    tried = sum(stats.values())
    print(f"\nfuzz seeded mutations: {tried} inputs in {time.perf_counter() - started:.1f}s: {dict(stats)}")
    assert tried == N_MUTATIONS
    assert stats["KBSyntaxError"] and stats["KBTypeError"] and stats["ok"], stats


def test_pathological_inputs():
    stats: Counter = Counter()
    deep = [
        "raw q(int).\npred p(int) { p(X) :- q(Y), X = Y" + " + 1" * 3000 + ". }\n",
        "raw q(any).\npred p(any) { p(X) :- q(X), X = " + "f(" * 3000 + "a" + ")" * 3000 + ". }\n",
        "raw q(int).\npred p(int) { p(X) :- q(Y), X = " + "(" * 3000 + "Y" + ")" * 3000 + ". }\n",
        "rule R priority 1 when " + ", ".join(f"p{i}(X)" for i in range(300)) + " do a.",
        "(" * 5000,
        "{" * 5000,
        "/*" * 3000,
        '"' + "\\" * 3001,
        "kb x." * 500,
        "\x00" * 100,
        "",
        " \n\t\r\x0c",
        "rule\x0cR priority 1 do a",
        "rule R priority 1\r do a",
        "type t.\u2028rule",
    ]
    for text in deep:
        run_one(text, stats)
    print(f"\nfuzz pathological: {len(deep)} inputs: {dict(stats)}")


_chars = st.text(
    alphabet=st.one_of(
        st.sampled_from(list("abcXY_019 \n\t.,(){}:-=!<>+*/\\@\"'[]#%")),
        st.characters(blacklist_categories=("Cs",)),
    ),
    max_size=300,
)
_soup = st.lists(st.sampled_from(VOCAB), max_size=60).map(" ".join)
_bytes = st.binary(max_size=300).map(lambda b: b.decode("utf-8", errors="replace"))


@st.composite
def _mutated(draw):
    rnd = random.Random(draw(st.integers(0, 2**32)))
    return mutate(window(rnd), rnd)


@settings(
    max_examples=N_EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(st.one_of(_chars, _soup, _bytes, _mutated()))
def test_hypothesis_inputs(text):
    stats = _HYP_STATS
    run_one(text, stats)


_HYP_STATS: Counter = Counter()


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    if _HYP_STATS:
        print(f"\nfuzz hypothesis: {sum(_HYP_STATS.values())} inputs: {dict(_HYP_STATS)}")


# ------------------------------------------------------------------ constants on either side of a comparison

_LEFT_CONSTANT = """
raw q(int).
threshold lim = 2 in [0, 5].
pred p(int) { p(N) :- q(N), q(X), BODY. }
"""


@pytest.mark.parametrize("body", ["lim < N", "a = X", "lim < count{ Y : q(Y) }"])
def test_comparison_with_a_constant_on_the_left(body):
    parse_text(_LEFT_CONSTANT.replace("BODY", body))


@pytest.mark.parametrize("body", ["N > lim", "X = a", "lim >= N", "a != X", "2 < count{ Y : q(Y) }", "f(X) = f(N)"])
def test_comparison_with_a_constant_on_the_right(body):
    parse_text(_LEFT_CONSTANT.replace("BODY", body))


# ------------------------------------------------------------------ regressions of bugs the fuzzers found

_ARITH = """
raw q(any).
primitive cmd(str).
skill go(N: any) = cmd("go {N}").
pred p(any) { p(X) :- BODY. }
rule R priority 1 when p(X) do go(X).
"""


@pytest.mark.parametrize("body", ["q(X / 2)", "q(Y), q(X + Y)", "q(X * 0)", "q(X + X)", "q(X \\ 3)"])
def test_checker_rejects_arithmetic_clingo_cannot_solve(body):
    """clingo's grounder only solves V + c, V - c, c * V and -V for V; the checker said these
    were safe and clingo then failed with a RuntimeError at the first decision."""
    from kintsugi.errors import KBTypeError

    with pytest.raises(KBTypeError, match="unsafe-variable"):
        check(kb_from_modules([parse_text(_ARITH.replace("BODY", body))]))


@pytest.mark.parametrize(
    "body, action",
    [("q(X + 1)", "go(1)"), ("q(2 * X - 1)", "go(2)"), ("q(-X)", "go(-3)"), ("q(f(X + 1))", "go(1)"), ("q(Y), q(X), X = Y + 1", "go(3)")],
)
def test_solvable_arithmetic_is_accepted_and_decides(body, action):
    from kintsugi.engine import Engine, State

    engine = Engine(check(kb_from_modules([parse_text(_ARITH.replace("BODY", body))])))
    assert engine.decide(State.of([("q", 3), ("q", 2), ("q", ["f", 2])])).action == action


@pytest.mark.parametrize("sep", ["\u2028", "\r", "\x0c", "\x85"])
def test_comment_with_a_unicode_line_separator_survives_formatting(sep):
    text = f"type t.\n// one{sep}two\nraw r(t).\n"
    module = parse_text(text, FILE)
    assert parse_text(format_module(module), FILE).entries == module.entries


def test_unterminated_entry_after_a_form_feed_points_inside_the_text():
    text = "type t.\x0craw r(t)"
    with pytest.raises(KBError) as info:
        parse_text(text, FILE)
    _check_locations(text, info.value)
