"""The tuning voices never share an accent (an espeak-ng base voice) with the held-out voices."""

from __future__ import annotations

from teachrl.speech.corpus import HELD_OUT_BASES, HELD_OUT_VOICES, TUNING_VOICES


def _base(voice: str) -> str:
    """``en-gb+m7`` -> ``en-gb``: the voice file whose pronunciation rules a variant uses."""
    return voice.split("+")[0]


def test_tuning_voices_are_accent_disjoint_from_the_held_out_voices() -> None:
    assert {_base(v) for v in HELD_OUT_VOICES} <= set(HELD_OUT_BASES)
    assert not {_base(v) for v in TUNING_VOICES} & set(HELD_OUT_BASES)
