"""How loud and urgent an utterance is, turned into an ``intensity`` that scales its reward.

Beyond the paper (its future work: "it is not the same to shout stop! ... than to tell gently the
robot to stop"). Loudness is the RMS level, in dBFS, of the loudest half of the speech (the
recognizer cuts the silence before and after it first, ``speech_bounds``, so that a long
recording does not dilute it); urgency is the speaking rate. Both are compared to
a reference and combined into one factor clamped to configurable bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IntensityConfig:
    """How loudness and speaking rate map to an intensity factor."""

    reference_dbfs: float = -20.0
    """The level of ordinary speech; an utterance at this level has loudness factor 1."""
    db_per_doubling: float = 10.0
    """How many dB louder than the reference doubles the intensity (and quieter halves it)."""
    reference_rate: float = 12.0
    """Ordinary speaking rate, in phones per second, where the urgency factor is 1."""
    rate_exponent: float = 0.5
    """Urgency factor = (rate / reference_rate) ** rate_exponent; 0 ignores speaking rate."""
    bounds: tuple[float, float] = (0.5, 2.0)
    """The intensity is clamped to [low, high]."""

    def __post_init__(self) -> None:
        low, high = self.bounds
        if not 0 < low <= 1 <= high:
            raise ValueError(
                f"intensity bounds must satisfy 0 < low <= 1 <= high, not {self.bounds}"
            )
        if self.db_per_doubling <= 0:
            raise ValueError("db_per_doubling must be positive")
        if self.reference_rate <= 0:
            raise ValueError("reference_rate must be positive")
        if self.rate_exponent < 0:
            raise ValueError("rate_exponent must be >= 0")


def loudness_dbfs(samples: np.ndarray, rate: int, frame_s: float = 0.025) -> float:
    """RMS level in dBFS of the loudest half of the 25 ms frames (-120 for silence).

    >>> round(loudness_dbfs(np.full(1600, 0.1, dtype=np.float32), 16000), 1)
    -20.0
    """
    n = max(1, int(rate * frame_s))
    usable = len(samples) - len(samples) % n
    if usable == 0:
        return -120.0
    energy = np.mean(samples[:usable].astype(np.float64).reshape(-1, n) ** 2, axis=1)
    # The loudest half of the frames is the speech: silence around the words is not counted.
    top = np.sort(energy)[len(energy) // 2 :]
    rms = float(np.sqrt(np.mean(top)))
    return max(-120.0, float(20.0 * np.log10(rms + 1e-12)))


def intensity(loudness: float, phones_per_second: float | None, config: IntensityConfig) -> float:
    """The reward scale of an utterance: louder and faster than ordinary speech weigh more.

    >>> cfg = IntensityConfig()
    >>> intensity(-20.0, None, cfg), intensity(-10.0, None, cfg), intensity(-40.0, None, cfg)
    (1.0, 2.0, 0.5)
    """
    factor = 2.0 ** ((loudness - config.reference_dbfs) / config.db_per_doubling)
    if phones_per_second and config.rate_exponent > 0:
        factor *= (phones_per_second / config.reference_rate) ** config.rate_exponent
    low, high = config.bounds
    return float(min(high, max(low, factor)))
