"""Checks more than one test directory makes (importable: ``tests/conftest.py`` puts this
directory on the path)."""

from __future__ import annotations


def assert_one_line_error(code: int, output: str, message: str) -> None:
    """A user's mistake: exit code 2 and one line, ``error: ...`` holding ``message``; never a
    traceback or a rich panel."""
    lines = [line for line in output.strip().splitlines() if line.strip()]
    assert code == 2, output
    assert len(lines) == 1, output
    assert lines[0].startswith("error: "), output
    assert "Traceback" not in output and "╭" not in output
    assert message in lines[0], lines[0]
