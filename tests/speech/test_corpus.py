"""The tuning voices never share an accent (an espeak-ng base voice) with the held-out voices;
flite, the second synthesizer, speaks as asked."""

from __future__ import annotations

import pytest

from teachrl.errors import UserError
from teachrl.speech.corpus import HELD_OUT_BASES, HELD_OUT_VOICES, TUNING_VOICES, synthesize
from teachrl.speech.recognizer import Recognizer


def _base(voice: str) -> str:
    """``en-gb+m7`` -> ``en-gb``: the voice file whose pronunciation rules a variant uses."""
    return voice.split("+")[0]


def test_tuning_voices_are_accent_disjoint_from_the_held_out_voices() -> None:
    assert {_base(v) for v in HELD_OUT_VOICES} <= set(HELD_OUT_BASES)
    assert not {_base(v) for v in TUNING_VOICES} & set(HELD_OUT_BASES)


def test_flite_speaks_at_the_asked_speed_and_is_heard(recognizer: Recognizer) -> None:
    # Another synthesizer than espeak-ng, which nothing was tuned on: a voice of each kind.
    slow = synthesize("stop", "flite:slt", 120)
    fast = synthesize("stop", "flite:slt", 180)
    assert slow.rate == 16000 and len(fast.samples) < 0.8 * len(slow.samples)
    assert synthesize("stop", "flite:kal", 150).rate == 8000
    # Heard as the best phrase (whether it is accepted is the benchmark's to measure).
    assert recognizer.recognize(slow.samples, slow.rate).best == "stop"


def test_a_missing_flite_voice_is_one_clear_error() -> None:
    with pytest.raises(UserError, match=r"flite has no voice 'nobody'; it has .*slt"):
        synthesize("stop", "flite:nobody")
