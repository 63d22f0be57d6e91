"""The pytest plugin of :mod:`kintsugi.testing` (entry point ``pytest11``): KB fixtures.

``kintsugi_kb``: an :class:`~kintsugi.engine.Engine` for the KB named by the test's
``@pytest.mark.kintsugi_kb("path/to.kb")`` marker, by indirect parametrization
(``@pytest.mark.parametrize("kintsugi_kb", ["a.kb", "b.kb"], indirect=True)``), or by the
``kintsugi_kb`` ini option; paths are relative to the rootdir. ``kb_loader``: a function
``path -> Engine``, cached for the session. A KB that does not type-check fails the test
with the checker's diagnostics.

Nothing heavy is imported until a fixture is used.
"""

from __future__ import annotations

from pathlib import Path

import pytest


def pytest_addoption(parser) -> None:
    parser.addini("kintsugi_kb", "default KB file for the kintsugi_kb fixture (relative to the rootdir)", default="")


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "kintsugi_kb(path): the KB the kintsugi_kb fixture loads (relative to the rootdir)")


@pytest.fixture(scope="session")
def kb_loader(pytestconfig):
    """``load(path) -> Engine``; each KB file is loaded and checked once per session."""
    cache: dict[str, object] = {}

    def load(path):
        from kintsugi.engine import Engine
        from kintsugi.errors import KBError

        p = Path(path)
        if not p.is_absolute():
            p = Path(pytestconfig.rootpath) / p
        key = str(p.resolve())
        if key not in cache:
            if not p.is_file():
                pytest.fail(f"kintsugi_kb: no KB file {p}", pytrace=False)
            try:
                cache[key] = Engine.from_file(p)
            except KBError as e:
                pytest.fail(f"kintsugi_kb: {p} does not type-check:\n{e.render()}", pytrace=False)
        return cache[key]

    return load


@pytest.fixture
def kintsugi_kb(request, kb_loader):
    """An Engine for the KB this test names (marker, indirect parameter, or ini option)."""
    path = getattr(request, "param", None)
    if path is None:
        marker = request.node.get_closest_marker("kintsugi_kb")
        if marker is not None and marker.args:
            path = marker.args[0]
    if path is None:
        path = request.config.getini("kintsugi_kb") or None
    if not path:
        pytest.fail("kintsugi_kb: name a KB with @pytest.mark.kintsugi_kb(PATH), indirect parametrization, or the kintsugi_kb ini option", pytrace=False)
    return kb_loader(path)
