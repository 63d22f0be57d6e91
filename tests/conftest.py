import os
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
