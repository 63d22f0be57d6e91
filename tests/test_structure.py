"""The code is easy to enter: no import cycles (module or function level), the core never
imports the harness or a domain, and every domain has the same shape."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from kintsugi.graphs import components

ROOT = Path(__file__).resolve().parents[1]
#: installed package -> repository folder (as setup.py maps them)
ROOTS = {"kintsugi": "kintsugi", "kintsugi.domains": "domains", "kintsugi.harness": "harness", "kintsugi.grammar": "grammar"}


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, folder in ROOTS.items():
        for f in sorted((ROOT / folder).rglob("*.py")):
            parts = list(f.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join([pkg, *parts])] = f
    return mods


MODULES = _modules()


def _targets(name: str, is_pkg: bool, node: ast.AST) -> list[str]:
    """Project modules an import statement loads (a submodule named in ``from pkg import sub`` counts as itself)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name in MODULES]
    assert isinstance(node, ast.ImportFrom)
    if node.level:
        base = name.split(".") if is_pkg else name.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        mod = ".".join(base + ([node.module] if node.module else []))
    else:
        mod = node.module or ""
    subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in MODULES]
    out = subs if len(subs) == len(node.names) else [mod, *subs]
    return [m for m in out if m in MODULES]


def imports_of(name: str, source: str, is_pkg: bool = False) -> set[str]:
    """The project modules a module's source imports anywhere (top level, inside functions,
    under ``if TYPE_CHECKING``): an import moved into a function still counts."""
    deps = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            deps.update(t for t in _targets(name, is_pkg, node) if t != name)
    return deps


def import_graph() -> dict[str, set[str]]:
    return {name: imports_of(name, path.read_text(encoding="utf-8"), path.name == "__init__.py") for name, path in MODULES.items()}


def test_the_walker_sees_imports_inside_functions_and_type_checking_blocks():
    source = """
from typing import TYPE_CHECKING
from . import ir
if TYPE_CHECKING:
    from .engine import Engine
def f():
    from .runner import run_bank
    import kintsugi.states
"""
    assert imports_of("kintsugi.whynot", source) == {"kintsugi.ir", "kintsugi.engine", "kintsugi.runner", "kintsugi.states"}
    assert imports_of("kintsugi.harness.search", "from .editor import SearchEditor", is_pkg=True) == {"kintsugi.harness.search.editor"}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module."""
    return [sorted(c) for c in components(sorted(graph), lambda v: sorted(graph[v])) if len(c) > 1]


def test_the_walker_finds_a_cycle_when_there_is_one():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    assert cycles(import_graph()) == []


CORE = [m for m in MODULES if m.startswith("kintsugi.") and not m.startswith(("kintsugi.domains", "kintsugi.harness", "kintsugi.grammar"))]
#: the command line composes everything, so it alone may reach the harness
APP = {"kintsugi.cli"}


def test_the_core_imports_no_domain():
    graph = import_graph()
    assert sorted(f"{m} -> {d}" for m in CORE if m not in APP for d in graph[m] if d.startswith("kintsugi.domains")) == []


def test_the_core_imports_the_harness_only_from_the_command_line():
    graph = import_graph()
    assert sorted(f"{m} -> {d}" for m in CORE if m not in APP for d in graph[m] if d.startswith("kintsugi.harness")) == []
    assert any(d.startswith("kintsugi.harness") for d in graph["kintsugi.cli"])  # the test would pass vacuously if the walker missed it


def test_the_reference_oracle_is_not_in_the_runtime_package():
    assert "kintsugi.reference" not in MODULES


# ------------------------------------------------------------------ one layout for every domain

#: the files every domain folder has (domains/README.md): registration, the Domain subclass,
#: the environment adapter, the S0 contract, and what a reader needs to know
DOMAIN_LAYOUT = ("__init__.py", "domain.py", "env.py", "contract.kb", "README.md")


def missing_layout_files(folder: Path) -> list[str]:
    return [f for f in DOMAIN_LAYOUT if not (folder / f).is_file()]


def _domain_folder(module: str) -> Path:
    assert module.startswith("kintsugi.domains."), module
    return ROOT / "domains" / Path(*module.split(".")[2:])


def _builtin_domains() -> dict[str, str]:
    from kintsugi.registry import BUILTIN_DOMAINS

    return dict(BUILTIN_DOMAINS)


def test_the_layout_check_reports_a_missing_file(tmp_path):
    for f in DOMAIN_LAYOUT:
        (tmp_path / f).write_text("", encoding="utf-8")
    assert missing_layout_files(tmp_path) == []
    (tmp_path / "env.py").unlink()
    (tmp_path / "README.md").unlink()
    assert missing_layout_files(tmp_path) == ["env.py", "README.md"]


def test_every_registered_domain_is_a_builtin_folder():
    from kintsugi.registry import domain_names

    assert sorted(domain_names()) == sorted(_builtin_domains())


@pytest.mark.parametrize("name, module", sorted(_builtin_domains().items()))
def test_every_domain_folder_has_the_same_shape(name, module):
    folder = _domain_folder(module)
    assert folder.is_dir(), f"{name}: no folder {folder}"
    assert missing_layout_files(folder) == [], f"{name} ({folder.relative_to(ROOT)}) lacks files of the domain layout"
    # the domain class lives in domain.py and is what __init__.py registers
    from kintsugi.registry import get_domain

    cls = type(get_domain(name))
    assert cls.__module__ == f"{module}.domain" and cls.name == name


def test_the_domains_readme_lists_every_domain():
    text = (ROOT / "domains" / "README.md").read_text(encoding="utf-8")
    for name, module in _builtin_domains().items():
        folder = _domain_folder(module).relative_to(ROOT / "domains").as_posix()
        assert f"| `{name}` | `{folder}/` |" in text, name


#: a domain imports the engine, its own package and what its family shares; the only edge
#: between two domains: pybullet_cover reuses cover's model, predicates and tasks
KNOWN_CROSS_DOMAIN = ["kintsugi.domains.predicators.pybullet_cover -> kintsugi.domains.predicators.cover"]
SHARED_DOMAIN_MODULES = ("kintsugi.domains.predicators.common", "kintsugi.domains.predicators.base")


def test_domains_import_no_other_domain_nor_the_harness_or_the_cli():
    graph = import_graph()
    packages = sorted(_builtin_domains().values(), key=len, reverse=True)

    def owner(m: str) -> str | None:
        return next((p for p in packages if m == p or m.startswith(p + ".")), None)

    cross, app = set(), []
    for m, deps in graph.items():
        if not m.startswith("kintsugi.domains."):
            continue
        for d in deps:
            if d.startswith(("kintsugi.harness", "kintsugi.cli", "kintsugi.commands")):
                app.append(f"{m} -> {d}")
            if d.startswith("kintsugi.domains.") and d not in SHARED_DOMAIN_MODULES and owner(m) and owner(d) and owner(d) != owner(m):
                cross.add(f"{owner(m)} -> {owner(d)}")
    assert app == []
    assert sorted(cross) == KNOWN_CROSS_DOMAIN


# ------------------------------------------------------------------ module size

#: a module longer than this is split at a seam (issue 18: "no module over about 600 lines")
MAX_MODULE_LINES = 650


def test_no_module_is_over_the_size_limit():
    packages = [ROOT / "kintsugi", ROOT / "harness", ROOT / "domains"]
    sizes = {str(p.relative_to(ROOT)): len(p.read_text(encoding="utf-8").splitlines()) for d in packages for p in d.rglob("*.py")}
    assert sizes, "no module found"
    assert {k: n for k, n in sizes.items() if n > MAX_MODULE_LINES} == {}
