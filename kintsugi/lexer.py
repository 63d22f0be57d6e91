"""A Pygments lexer for Kintsugi ``.kb`` files.

Registered through the ``pygments.lexers`` entry point, so ``pygmentize -l kintsugi FILE``
works once the package is installed; the HTML report highlights KB sources with it.

Token classes (one per syntactic role, so a theme colours every part of a KB):

======================  ==============================================================
``Comment.Single``      ``// ...``
``Comment.Multiline``   ``/* ... */``
``Keyword.Declaration`` entry keywords: ``rule``, ``pred``, ``operator``, ``task``, ...
``Keyword``             clause keywords: ``priority``, ``when``, ``do``, ``pre``, ...
``Keyword.Namespace``   ``kb``, ``include``
``Operator.Word``       ``not``, ``prev``
``Keyword.Constant``    ``true``
``Keyword.Type``        types in signatures and parameters (``raw got(item, int)``, ``R: recep``)
``Name.Function``       the name an entry declares (``rule GrabTarget``, ``pred near``)
``Name.Builtin``        aggregates ``count``, ``sum``, ``min``, ``max`` before ``{``
``Name.Tag``            predicate names in literals and heads (``at(R)``)
``Name.Decorator``      annotations ``@prov``
``Name.Variable``       variables ``X``, ``Item``, ``_``
``Name.Constant``       constants ``fridge_1``
``Literal.String``      ``"..."``
``Literal.Number``      integers
``Operator``            ``:-``, comparisons, arithmetic
``Punctuation``         ``( ) { } [ ] , . : ;``
======================  ==============================================================
"""

from __future__ import annotations

from pygments.lexer import RegexLexer, bygroups, words
from pygments.token import Comment, Keyword, Name, Number, Operator, Punctuation, String, Whitespace

__all__ = ["KintsugiLexer"]

#: keywords that start an entry (and the name it declares follows them)
DECLARATIONS = (
    "source", "raw", "primitive", "field", "ground", "target", "pred", "relation", "affordance",
    "threshold", "type", "object", "skill", "operator", "rule", "monitor", "recovery", "task", "step",
)
SIGNATURE_KINDS = ("raw", "primitive", "field", "ground", "target", "pred", "relation", "affordance")
CLAUSE_KEYWORDS = ("pre", "eff", "priority", "when", "do", "recover", "protect", "for", "until", "done", "in")
AGGREGATES = ("count", "sum", "min", "max")

_IDENT_L = r"[a-z][A-Za-z0-9_]*"
_IDENT_ANY = r"[A-Za-z_][A-Za-z0-9_]*"


class KintsugiLexer(RegexLexer):
    """Lexer for the Kintsugi KB language (``grammar/kintsugi.lark``)."""

    name = "Kintsugi"
    aliases = ["kintsugi", "kb"]
    filenames = ["*.kb"]
    mimetypes = ["text/x-kintsugi"]

    tokens = {
        "root": [
            (r"\s+", Whitespace),
            (r"//[^\n]*", Comment.Single),
            (r"/\*(.|\n)*?\*/", Comment.Multiline),
            (r'"([^"\\\n]|\\.)*"', String.Double),
            (r"@" + _IDENT_L, Name.Decorator),
            # `kb name.` and `include "file".`
            (r"(kb)(\s+)(" + _IDENT_L + r")", bygroups(Keyword.Namespace, Whitespace, Name.Namespace)),
            (words(("include",), suffix=r"\b"), Keyword.Namespace),
            # declarations with a signature of types: `raw got(item, int)`, `pred near(obj) {`
            (r"(" + "|".join(SIGNATURE_KINDS) + r")\b(\s+)(" + _IDENT_L + r")(\s*)(\()",
             bygroups(Keyword.Declaration, Whitespace, Name.Function, Whitespace, Punctuation), "signature"),
            (r"(type)\b(\s+)(" + _IDENT_L + r")(\s*)(<)(\s*)(" + _IDENT_L + r")",
             bygroups(Keyword.Declaration, Whitespace, Name.Function, Whitespace, Operator, Whitespace, Keyword.Type)),
            (r"(object)\b(\s+)(" + _IDENT_L + r")(\s*)(:)(\s*)(" + _IDENT_L + r")",
             bygroups(Keyword.Declaration, Whitespace, Name.Function, Whitespace, Punctuation, Whitespace, Keyword.Type)),
            # parameter types: `skill CRAFT(C: str)`, `operator go(R: recep)`, `task t(G: item)`
            (r"([A-Z_][A-Za-z0-9_]*)(\s*)(:)(\s*)(" + _IDENT_L + r")(?=\s*[,)])",
             bygroups(Name.Variable, Whitespace, Punctuation, Whitespace, Keyword.Type)),
            # an entry keyword and the name it declares (`rule GrabTarget`, `pred near`)
            (r"(" + "|".join(DECLARATIONS) + r")\b(\s+)(" + _IDENT_ANY + r")", bygroups(Keyword.Declaration, Whitespace, Name.Function)),
            (words(DECLARATIONS, suffix=r"\b"), Keyword.Declaration),
            # rule and monitor names referred to by `recover`, `for`, `protect` and task steps
            (r"(recover|for)(\s+)(" + _IDENT_ANY + r")", bygroups(Keyword, Whitespace, Name.Function)),
            (r"protect\b", Keyword, "protect"),
            (r"(:)(\s*)([A-Z][A-Za-z0-9_]*)(?=\s+(until|step|done)\b|\s*\.|\s*\n)", bygroups(Punctuation, Whitespace, Name.Function)),
            (words(CLAUSE_KEYWORDS, suffix=r"\b"), Keyword),
            (words(("not", "prev"), suffix=r"\b"), Operator.Word),
            (words(("true",), suffix=r"\b"), Keyword.Constant),
            (words(AGGREGATES, suffix=r"(?=\s*\{)"), Name.Builtin),
            # a predicate (or compound term) is a lowercase name followed by `(`
            (_IDENT_L + r"(?=\s*\()", Name.Tag),
            (r"[A-Z_][A-Za-z0-9_]*", Name.Variable),
            (_IDENT_L, Name.Constant),
            (r"[0-9]+", Number.Integer),
            (r":-|<=|>=|!=|<|>|=|\+|-|\*|/|\\", Operator),
            (r"[(){}\[\],.:;]", Punctuation),
        ],
        # the argument types of a raw fact, primitive or relation
        "signature": [
            (r"\s+", Whitespace),
            (_IDENT_L, Keyword.Type),
            (r",", Punctuation),
            (r"\)", Punctuation, "#pop"),
            (r"", Whitespace, "#pop"),
        ],
        # `protect A, B.`: the names of the rules a monitor yields to
        "protect": [
            (r"\s+", Whitespace),
            (_IDENT_ANY, Name.Function),
            (r",", Punctuation),
            (r"\.", Punctuation, "#pop"),
            (r"", Whitespace, "#pop"),
        ],
    }
