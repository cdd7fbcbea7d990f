"""Shared by every test: the benchmarks' scripts import as modules (``import kill_runs``), so a
test can check a benchmark's own functions and their docstring examples; and the checks that
several test directories make (``from checks import assert_one_line_error``)."""

from __future__ import annotations

import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
sys.path.insert(0, str(Path(__file__).resolve().parent))
