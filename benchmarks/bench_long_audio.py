"""Decoding time of long recordings: seconds per minute of audio, for 1, 5 and 10 minutes.

``teachrl hear FILE.wav`` cuts a recording longer than ``LONG_RECORDING`` into utterances with
the Endpointer (as a stream) instead of decoding it as one search, whose cost grows with the
square of its length. This prints what that costs per minute of audio, for a teaching-like
recording (a phrase every few seconds over a room-noise floor) and for room noise alone;
the target is at most 0.1 of the audio's length (6 s per minute), the same at every length.

    .venv/bin/python benchmarks/bench_long_audio.py            # 1, 5 and 10 minutes
    .venv/bin/python benchmarks/bench_long_audio.py --minutes 1 2
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from teachrl.speech.audio import MODEL_RATE, read_wav, resample, write_wav
from teachrl.speech.corpus import speech_stream, synthesize
from teachrl.speech.recognizer import Recognizer, RecognizerConfig
from teachrl.storage.vocabulary import load_vocabulary

PHRASES = ("good", "move down", "terrible", "stop", "go to your right", "not that way")


def teaching_audio(minutes: float, rng: np.random.Generator) -> np.ndarray:
    """``minutes`` of a teacher speaking: the phrases in turn, 2 s apart, over -60 dBFS noise."""
    clips = [resample(synthesize(p).samples, 22050) for p in PHRASES]
    n = int(minutes * 60 / (2.0 + np.mean([len(c) for c in clips]) / MODEL_RATE))
    x, _ = speech_stream([clips[i % len(clips)] for i in range(n)], MODEL_RATE, rng, gap=2.0)
    return x


def main() -> None:
    """Write each recording as a WAV, hear it as ``teachrl hear`` does, print the timings."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[1.0, 5.0, 10.0])
    args = parser.parse_args()
    recognizer = Recognizer(load_vocabulary(), RecognizerConfig(adaptation=None))
    rng = np.random.default_rng(0)
    table = Table(title="Decoding a long WAV recording (teachrl hear FILE.wav)")
    for col in ("audio", "minutes", "utterances", "accepted", "seconds", "s per minute", "RTF"):
        table.add_column(col, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        for minutes in args.minutes:
            n = round(minutes * 60 * MODEL_RATE)
            for name, x in (
                ("teaching", teaching_audio(minutes, rng)[:n]),
                ("room noise", rng.normal(0, 1e-3, n).astype(np.float32)),
            ):
                path = Path(tmp) / "long.wav"
                write_wav(path, x, MODEL_RATE)
                start = time.perf_counter()
                audio = read_wav(path)
                heard = recognizer.recognize_recording(audio)
                seconds = time.perf_counter() - start
                table.add_row(
                    name,
                    f"{audio.duration / 60:.1f}",
                    str(len(heard)),
                    str(sum(r.text is not None for _, r in heard)),
                    f"{seconds:.1f}",
                    f"{seconds / (audio.duration / 60):.2f}",
                    f"{seconds / audio.duration:.3f}",
                )
    Console(width=120).print(table)
    print("target: RTF <= 0.1 (6 s per minute of audio), the same at every length")


if __name__ == "__main__":
    main()
