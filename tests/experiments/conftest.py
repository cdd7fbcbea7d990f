"""Tiny experiments on the kinematic simulator, shared by the experiment tests."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import pytest

from teachrl.experiments.paper import PaperConfig


def tiny_config(out: Path, **changes: object) -> PaperConfig:
    """Two repetitions of three conditions, a handful of episodes each: seconds, not minutes."""
    config = PaperConfig(
        out=out,
        env="kinematic",
        reps=2,
        seed=7,
        conditions=("rl", "hd-s-rl", "hd-s-rl-fb"),
        episodes=6,
        snapshot_every=2,
        snapshot_tasks=3,
        demos=2,
        simulation_seconds=2.0,
        practice_first=2.0,
        test_episodes=5,
        workers=2,
    )
    return dataclasses.replace(config, **changes)


@pytest.fixture
def tiny(tmp_path: Path) -> PaperConfig:
    """A tiny experiment in a fresh directory."""
    return tiny_config(tmp_path / "exp")


@pytest.fixture
def make_config() -> Callable[..., PaperConfig]:
    """:func:`tiny_config`, for tests that need another directory or other settings."""
    return tiny_config
