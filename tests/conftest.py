import os
import resource
from pathlib import Path

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_KB = ROOT / "kb" / "examples" / "kitchen.kb"


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def kitchen_engine():
    from kintsugi.engine import Engine

    return Engine.from_file(EXAMPLE_KB)


def pytest_collection_modifyitems(config, items):
    # the per-test timeout (pyproject.toml) guards the default run; whole-bank rollouts behind
    # the slow marker get hours, unless the test names its own timeout
    for item in items:
        if item.get_closest_marker("slow") and not item.get_closest_marker("timeout"):
            item.add_marker(pytest.mark.timeout(4 * 3600))


@pytest.fixture(autouse=True)
def _data_limit_unchanged():
    """The grounding guard lowers the process's data limit around each decision; a limit left
    lowered breaks whatever runs next (a browser, MuJoCo), so the test that leaves it fails."""
    before = resource.getrlimit(resource.RLIMIT_DATA)
    yield
    after = resource.getrlimit(resource.RLIMIT_DATA)
    if after != before:
        resource.setrlimit(resource.RLIMIT_DATA, before)
        pytest.fail(f"the test left the process's data limit at {after} (it was {before})")
