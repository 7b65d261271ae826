"""The examples in paper/'s docstrings run (paper/ is not among pytest's doctest paths)."""

from __future__ import annotations

import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["analysis", "figures", "protocol", "published"])
def test_the_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(f"paper.{name}")
    failed, tried = doctest.testmod(module)
    assert tried > 0
    assert failed == 0
