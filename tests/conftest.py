import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
PRESETS = ROOT / "presets"
PAPER = PRESETS / "paper-section-vi.json"


@pytest.fixture(scope="session")
def paper():
    import core
    return core.load_preset(PAPER)


@pytest.fixture(scope="session")
def paper_run(paper):
    import core
    return core.simulate(paper)
