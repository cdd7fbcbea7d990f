"""Phonetic matching of a phone-loop decode against phrase pronunciations."""

from __future__ import annotations

from teachrl.speech.phonematch import distance, phones_heard, phrase_distance


def test_identical_phones_cost_nothing_and_fillers_are_dropped() -> None:
    assert phones_heard("SIL G UH D +NSN+ SIL") == ("G", "UH", "D")
    assert distance(("G", "UH", "D"), ("G", "UH", "D")) == 0.0


def test_the_closer_phrase_wins() -> None:
    heard = phones_heard("SIL OW D SIL")  # what the phone loop hears for an espeak-ng "good"
    good = phrase_distance([("G", "UH", "D"), ("G", "OW", "D")], heard)
    goal = phrase_distance([("G", "OW", "L")], heard)
    assert good < goal
