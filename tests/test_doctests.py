"""The examples in the docstrings of the package and the benchmarks run, so that they cannot
drift from the code they show."""

from __future__ import annotations

import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import teachrl

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = sorted(m.name for m in pkgutil.walk_packages(teachrl.__path__, "teachrl."))
# Importable as modules: tests/conftest.py puts benchmarks/ on the path.
BENCHMARKS = sorted(p.stem for p in (ROOT / "benchmarks").glob("*.py"))


@pytest.mark.parametrize("name", PACKAGE + BENCHMARKS)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed"
