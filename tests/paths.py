"""Where the tests' data files live."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MOVINGAI_DIR = REPO / "tests" / "data" / "movingai"
MOVINGAI_MAP = MOVINGAI_DIR / "random-32-32-20.map"
MOVINGAI_SCEN = MOVINGAI_DIR / "random-32-32-20-random-1.scen"
