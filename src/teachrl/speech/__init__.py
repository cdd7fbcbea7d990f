"""Teaching by voice: pocketsphinx recognition of the teaching vocabulary.

The recognizer (:mod:`teachrl.speech.recognizer`) turns an utterance into a vocabulary phrase
with a calibrated confidence and an intensity (how loud and urgent it was); the speech channel
(:mod:`teachrl.speech.channel`) lets the simulated teacher speak through espeak-ng and this
recognizer, so experiments meet real recognition errors. pocketsphinx is the ``speech`` extra and
is imported only when a recognizer is built.
"""

from __future__ import annotations

from teachrl.speech.audio import Audio, read_wav
from teachrl.speech.recognizer import Recognition, Recognizer, RecognizerConfig, hear_file

__all__ = ["Audio", "Recognition", "Recognizer", "RecognizerConfig", "hear_file", "read_wav"]
