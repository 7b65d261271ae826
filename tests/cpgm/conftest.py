"""Shared fixtures of the planning-core tests."""

from __future__ import annotations

from pathlib import Path

import pytest

import cpgm
from tests.paths import MOVINGAI_MAP, MOVINGAI_SCEN


@pytest.fixture(scope="session", autouse=True)
def _compiled_kernels() -> None:
    """Load the kernels once, so that no test pays compilation inside a timed search."""
    cpgm.warmup()


@pytest.fixture(scope="session")
def movingai_files() -> tuple[Path, Path]:
    """The MovingAI map and scenario files (``tests/data/movingai``)."""
    return MOVINGAI_MAP, MOVINGAI_SCEN


@pytest.fixture
def point_robot() -> cpgm.Robot:
    """Ri = Rw = 0: only the obstacle cells themselves are blocked."""
    return cpgm.Robot.circle(0.0)


@pytest.fixture
def traditional() -> cpgm.PlannerParams:
    """The paper's baseline: mu1 = 1, mu2 = 0 (pure path length)."""
    return cpgm.PlannerParams(mu1=1.0, mu2=0.0)
