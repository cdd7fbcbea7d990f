"""The examples in the docstrings of the package and the benchmarks run, so that they cannot
drift from the code they show."""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import pkgutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

import teachrl

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = sorted(m.name for m in pkgutil.walk_packages(teachrl.__path__, "teachrl."))
BENCHMARKS = sorted(p.stem for p in (ROOT / "benchmarks").glob("*.py"))


def _benchmark(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up here
    spec.loader.exec_module(module)
    return module


def _run(module: ModuleType) -> None:
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed"


@pytest.mark.parametrize("name", PACKAGE)
def test_package_examples(name: str) -> None:
    _run(importlib.import_module(name))


@pytest.mark.parametrize("name", BENCHMARKS)
def test_benchmark_examples(name: str) -> None:
    _run(_benchmark(name))
