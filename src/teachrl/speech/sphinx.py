"""Small helpers over pocketsphinx's ``Decoder``, shared by the recognizer and the aligner."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


def run_utterance(decoder: Any, pcm: bytes) -> None:
    """Decode one whole utterance of 16-bit PCM with a decoder's active search."""
    decoder.start_utt()
    decoder.process_raw(pcm, full_utt=True)
    decoder.end_utt()


def add_pronunciations(decoder: Any, pronunciations: Iterable[tuple[str, str]]) -> None:
    """Give a decoder every (dictionary name, phones) it does not already have so."""
    for name, phones in pronunciations:
        if decoder.lookup_word(name) != phones:
            decoder.add_word(name, phones, False)
