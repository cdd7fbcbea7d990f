"""Speech recognition benchmark: utterance accuracy per held-out voice, rejection, real-time factor.

Builds a corpus with espeak-ng voices the recognizer was never tuned on (clean and with 20 dB
white noise), decodes it with the tuned recognizer and, in the same run, with a plain JSGF
grammar at default decoder settings, and prints both, each utterance on its own. Then decodes
the same utterances again as one teaching session per voice (shuffled), with the recognizer
adapting to the speaker as it goes, as ``teach --voice`` does. Also measures how much
out-of-vocabulary speech and noise is rejected.

    .venv/bin/python benchmarks/bench_speech.py            # full corpus (about 10 minutes)
    .venv/bin/python benchmarks/bench_speech.py --quick    # one speed, no noise
    .venv/bin/python benchmarks/bench_speech.py --no-stream  # files only (about 5 minutes)
    .venv/bin/python benchmarks/bench_speech.py --padded   # also: files with long silences
    .venv/bin/python benchmarks/bench_speech.py --voices tuning  # the tuning voices (in-sample)
    .venv/bin/python benchmarks/bench_speech.py --voices flite   # another synthesizer's voices

The same utterances are also joined into streams over a room-noise floor and cut by the
Endpointer, as the microphone path (``teachrl hear --mic``, ``teach --voice``) does, once at
the Endpointer's own bounds and as the default path does: the stretch ``segment_utterances``
cuts, trimmed to the speech by the recognizer, without and with speaker adaptation.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from teachrl.speech.audio import MODEL_RATE, float_to_pcm16, read_wav, resample, write_wav
from teachrl.speech.corpus import (
    FLITE_HELD_OUT_VOICES,
    HELD_OUT_SPEEDS,
    HELD_OUT_VOICES,
    TUNING_SPEEDS,
    TUNING_VOICES,
    CorpusItem,
    build_corpus,
    speech_stream,
    synthesize,
)
from teachrl.speech.grammar import jsgf_grammar
from teachrl.speech.microphone import CHUNK_BYTES, ENDPOINT_CONTEXT, utterance_spans
from teachrl.speech.recognizer import Recognition, Recognizer, RecognizerConfig
from teachrl.speech.sphinx import run_utterance
from teachrl.storage.vocabulary import load_vocabulary

OUT_OF_VOCABULARY = ("banana", "hello there", "seven", "what time is it", "yellow", "computer")
STREAM_CUTS = {
    "the Endpointer's bounds": (0.0, False, False),
    f"widened by {ENDPOINT_CONTEXT:g} s, silence trimmed": (ENDPOINT_CONTEXT, True, False),
    "the same, adapting to each voice (default)": (ENDPOINT_CONTEXT, True, True),
}
"""How the stream section cuts utterances: seconds kept around the Endpointer's bounds, whether
the recognizer trims them to the speech (``RecognizerConfig.trim_silence``), and whether it
adapts to the speaker (one session per voice, its streams in turn)."""


def plain_jsgf_decoder(vocabulary: object) -> object:
    """The baseline: one JSGF rule listing the phrases, default pocketsphinx settings."""
    from pocketsphinx import Decoder

    d = Decoder(samprate=16000, lm=None, loglevel="FATAL")
    d.add_jsgf_string("plain", jsgf_grammar(vocabulary))  # type: ignore[arg-type]
    d.activate_search("plain")
    return d


def plain_decode(decoder: object, samples: np.ndarray, rate: int) -> str:
    """Decode with the baseline decoder (resampled correctly, nothing else)."""
    run_utterance(decoder, float_to_pcm16(resample(samples, rate)))
    hyp = decoder.hyp()  # type: ignore[attr-defined]
    return hyp.hypstr if hyp is not None else ""


def tally(s: Mapping[str, list[Any]], res: Recognition | None, phrase: str) -> None:
    """Count one result (None: no utterance to recognize) against the phrase said."""
    s["best"].append(res is not None and res.best == phrase)
    s["accepted"].append(res is not None and res.text == phrase)
    s["wrong"].append(res is not None and res.text not in (None, phrase))


def stream_results(
    recognizer: Recognizer, items: list[CorpusItem], snrs: tuple[float | None, ...]
) -> dict[str, dict[str, list[bool]]]:
    """Each (voice, speed)'s clean utterances as one stream per noise condition, cut by the
    Endpointer with each of :data:`STREAM_CUTS` and recognized. A clip is scored on the cut that
    overlaps it most; one with no cut, or whose cut holds another clip as well, counts as wrong
    (``missed`` / ``merged``)."""
    groups: dict[tuple[str, int], list[CorpusItem]] = defaultdict(list)
    for item in items:
        if item.snr_db is None:
            groups[(item.voice, item.speed)].append(item)
    rng = np.random.default_rng(1)
    # A recognizer of its own for each section (a decoder's front end carries state from one
    # utterance to the next, so sharing one would make a section's figures depend on the other's).
    recognizers = {
        (True, False): recognizer,
        (False, False): Recognizer(
            recognizer.vocabulary, replace(recognizer.config, trim_silence=False)
        ),
        (True, True): Recognizer(recognizer.vocabulary),
    }
    out: dict[str, dict[str, list[bool]]] = defaultdict(lambda: defaultdict(list))
    speaker = None
    for (voice, _speed), group in groups.items():
        if voice != speaker:
            recognizers[(True, True)].reset_speaker()
            speaker = voice
        clips = []
        for item in group:
            audio = read_wav(item.path)
            clips.append(resample(audio.samples, audio.rate, MODEL_RATE))
        for snr in snrs:
            x, spans = speech_stream(clips, MODEL_RATE, rng, snr_db=snr)
            pcm = float_to_pcm16(x)
            chunks = [pcm[i : i + CHUNK_BYTES] for i in range(0, len(pcm), CHUNK_BYTES)]
            for name, (context, trim, adapt) in STREAM_CUTS.items():
                hearer = recognizers[(trim, adapt)]
                cuts = [
                    (first, first + len(p) // 2, hearer.recognize_pcm(p, MODEL_RATE))
                    for first, p in utterance_spans(chunks, context=context)
                ]
                for item, (a, b) in zip(group, spans, strict=True):
                    overlaps = [min(b, e) - max(a, f) for f, e, _ in cuts]
                    i = int(np.argmax(overlaps)) if cuts else -1
                    s = out[name]
                    missed = i < 0 or overlaps[i] <= 0
                    merged = (
                        not missed
                        and sum(
                            min(e, cuts[i][1]) - max(f, cuts[i][0]) > 0.5 * (e - f)
                            for f, e in spans
                        )
                        > 1
                    )
                    tally(s, None if missed or merged else cuts[i][2], item.phrase)
                    s["missed"].append(missed)
                    s["merged"].append(merged)
    return out


def padded_results(
    recognizer: Recognizer, items: list[CorpusItem]
) -> dict[str, dict[str, list[bool]]]:
    """The files again with 0.5 s of room noise ahead and 1 s after, as a person's recording
    has, recognized with and without trimming the excess silence."""
    rng = np.random.default_rng(2)
    untrimmed = Recognizer(recognizer.vocabulary, replace(recognizer.config, trim_silence=False))
    out: dict[str, dict[str, list[bool]]] = defaultdict(lambda: defaultdict(list))
    for item in items:
        audio = read_wav(item.path)
        x = resample(audio.samples, audio.rate)
        # The noise of a noisy file goes on; a clean one gets a -60 dBFS room-noise floor.
        sigma = float(np.std(x[-160:])) if item.snr_db is not None else 1e-3
        if item.snr_db is None:
            x = x + rng.normal(0, sigma, len(x)).astype(np.float32)
        pad = [rng.normal(0, sigma, round(k * MODEL_RATE)).astype(np.float32) for k in (0.5, 1.0)]
        padded = np.concatenate([pad[0], x, pad[1]])
        for name, hearer in (("untrimmed", untrimmed), ("excess silence trimmed", recognizer)):
            tally(out[name], hearer.recognize(padded), item.phrase)
    return out


def session_results(vocabulary: Any, items: list[CorpusItem]) -> dict[str, dict[str, list[Any]]]:
    """Each voice's utterances as one teaching session, in a shuffled order (seeded by the
    voice), heard by the default recognizer, which adapts to the speaker as it goes
    (``RecognizerConfig.adaptation``); the speaker is forgotten between voices. Also counts the
    utterances after the first transform ("adapted") and the decode time with the adaptation's
    own work (aligning accepted utterances, fitting transforms, rebuilding decoders) included."""
    recognizer = Recognizer(vocabulary)
    by_voice: dict[str, list[CorpusItem]] = defaultdict(list)
    for item in items:
        by_voice[item.voice].append(item)
    out: dict[str, dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
    for voice, group in by_voice.items():
        order = list(group)
        np.random.default_rng(sum(map(ord, voice))).shuffle(order)  # type: ignore[arg-type]
        recognizer.reset_speaker()
        for item in order:
            audio = read_wav(item.path)
            adapted = recognizer.adapted > 0
            start = time.perf_counter()
            res = recognizer.recognize(audio.samples, audio.rate)
            seconds = time.perf_counter() - start  # with the adaptation after the result
            for key in (voice, "overall"):
                s = out[key]
                tally(s, res, item.phrase)
                if adapted:
                    s["adapted"].append(res.best == item.phrase)
                s["audio_s"].append(res.duration)
                s["decode_s"].append(seconds)
    return out


def accuracy_table(
    title: str,
    first: str,
    results: Mapping[str, Mapping[str, list[Any]]],
    extra: Mapping[str, Callable[[Mapping[str, list[Any]]], str]],
) -> Table:
    """A row per voice or condition: n, best phrase, accepted and right, accepted but wrong, the
    ``extra`` columns, and the real-time factor; the overall row in bold."""
    table = Table(title=title)
    table.add_column(first)
    for col in ("n", "best", "accepted", "accepted wrong", *extra, "RTF"):
        table.add_column(col, justify="right")
    for key, s in results.items():
        table.add_row(
            key,
            str(len(s["best"])),
            *(f"{np.mean(s[k]):.1%}" for k in ("best", "accepted", "wrong")),
            *(cell(s) for cell in extra.values()),
            f"{sum(s['decode_s']) / sum(s['audio_s']):.3f}",
            style="bold" if key == "overall" else None,
        )
    return table


def share_table(
    title: str, first: str, results: dict[str, dict[str, list[bool]]], columns: tuple[str, ...]
) -> Table:
    """A table of the share of True in each of ``columns``, a row per entry of ``results``."""
    names = {"wrong": "accepted wrong"}
    table = Table(title=title)
    table.add_column(first)
    for col in ("n", *columns):
        table.add_column(names.get(col, col), justify="right")
    for key, s in results.items():
        table.add_row(key, str(len(s["best"])), *(f"{np.mean(s[k]):.1%}" for k in columns))
    return table


def main() -> None:
    """Run the benchmark and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one speed, clean audio only")
    parser.add_argument(
        "--no-stream", action="store_true", help="skip the streams cut by the Endpointer"
    )
    parser.add_argument(
        "--padded", action="store_true", help="also the files with long silences around them"
    )
    parser.add_argument(
        "--voices",
        choices=("held-out", "tuning", "flite"),
        default="held-out",
        help="which voices (tuning: what the settings were fitted on, so in-sample; flite: "
        "another synthesizer's, at the held-out speeds)",
    )
    parser.add_argument(
        "--phrase-confidence",
        type=float,
        default=0.0,
        metavar="BAR",
        help="each utterance alone with RecognizerConfig.keyword_phrase_confidence at BAR "
        "(the sessions keep the default)",
    )
    args = parser.parse_args()
    if not 0 <= args.phrase_confidence <= 1:
        parser.error("--phrase-confidence must be between 0 and 1")
    vocab = load_vocabulary()
    # Which voices, at which speeds, and what to call them in the tables.
    voices, all_speeds, kind = {
        "tuning": (TUNING_VOICES, TUNING_SPEEDS, "tuning (in-sample) espeak-ng"),
        "held-out": (HELD_OUT_VOICES, HELD_OUT_SPEEDS, "held-out espeak-ng"),
        "flite": (FLITE_HELD_OUT_VOICES, HELD_OUT_SPEEDS, "flite, held out"),
    }[args.voices]
    speeds = all_speeds[1:2] if args.quick else all_speeds  # --quick: the middle speed
    snrs = (None,) if args.quick else (None, 20.0)
    console = Console(width=120)
    # Each utterance on its own: no speaker adaptation (the sessions section adapts).
    recognizer = Recognizer(
        vocab, RecognizerConfig(adaptation=None, keyword_phrase_confidence=args.phrase_confidence)
    )
    # pocketsphinx alone (no keyword classifier), decoded only where the classifier had a say
    # (elsewhere the default's result is pocketsphinx's own).
    alone = Recognizer(vocab, RecognizerConfig(adaptation=None, keywords=False))
    baseline = plain_jsgf_decoder(vocab)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        items = build_corpus(vocab.phrases, voices, speeds, tmp, snrs=snrs)
        console.print(
            f"corpus: {len(items)} utterances, {len(voices)} {kind} voices x speeds "
            f"{speeds} x noise {snrs}, built in {time.perf_counter() - t0:.0f} s"
        )
        stats: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        audio_s = decode_s = decode_cpu_s = 0.0
        for item in items:
            audio = read_wav(item.path)
            res = recognizer.recognize(audio.samples, audio.rate)
            audio_s += res.duration
            decode_s += res.decode_seconds
            decode_cpu_s += res.decode_cpu_seconds
            plain = plain_decode(baseline, audio.samples, audio.rate)
            changed = res.evidence.get("keyword_changed", 0.0) > 0
            own = alone.recognize(audio.samples, audio.rate) if changed else res
            for key in (item.voice, f"noise {item.snr_db or 'clean'}", "overall"):
                s = stats[key]
                tally(s, res, item.phrase)
                s["alone_best"].append(own.best == item.phrase)
                s["alone_accepted"].append(own.text == item.phrase)
                s["keyword"].append(changed)
                s["plain"].append(plain == item.phrase)
                s["audio_s"].append(res.duration)
                s["decode_s"].append(res.decode_seconds)
        # Out-of-vocabulary speech and noise: should be rejected.
        rejected: dict[str, list[bool]] = defaultdict(list)
        rng = np.random.default_rng(0)
        for voice in voices:
            for text in OUT_OF_VOCABULARY:
                a = synthesize(text, voice, 150)
                rejected["out-of-vocabulary speech"].append(
                    recognizer.recognize(a.samples, a.rate).text is None
                )
        for level in (0.02, 0.05, 0.1, 0.2, 0.3, 0.5):
            for _ in range(3):
                noise = rng.normal(0, level, 16000).astype(np.float32)
                write_wav(f"{tmp}/noise.wav", noise, 16000)
                rejected["white noise"].append(
                    recognizer.recognize_file(f"{tmp}/noise.wav").text is None
                )
        sessions = session_results(vocab, items)
        streams = {} if args.no_stream else stream_results(recognizer, items, snrs)
        padded = padded_results(recognizer, items) if args.padded else {}

    console.print(
        accuracy_table(
            f"Utterance accuracy on {kind} voices (whole vocabulary), each utterance alone",
            "voice / condition",
            stats,
            {
                "plain JSGF": lambda s: f"{np.mean(s['plain']):.1%}",
                "no keywords: best": lambda s: f"{np.mean(s['alone_best']):.1%}",
                "no keywords: accepted": lambda s: f"{np.mean(s['alone_accepted']):.1%}",
                "classifier had a say": lambda s: f"{np.mean(s['keyword']):.1%}",
            },
        )
    )
    console.print(
        accuracy_table(
            "The same utterances as one teaching session per voice, the recognizer adapting to "
            "the speaker (default)",
            "voice",
            sessions,
            {"best once adapted": lambda s: f"{np.mean(s['adapted']):.1%} of {len(s['adapted'])}"},
        )
    )
    rej = Table(title="Rejection (confidence below the threshold)")
    rej.add_column("input")
    rej.add_column("n", justify="right")
    rej.add_column("rejected", justify="right")
    for key, r in rejected.items():
        rej.add_row(key, str(len(r)), f"{np.mean(r):.1%}")
    console.print(rej)
    if streams:
        console.print(
            share_table(
                "The same utterances in streams cut by the Endpointer (microphone path)",
                "cut",
                streams,
                ("best", "accepted", "wrong", "missed", "merged"),
            )
        )
    if padded:
        console.print(
            share_table(
                "The same files with 0.5 s of room noise ahead and 1 s after",
                "recognizer",
                padded,
                ("best", "accepted", "wrong"),
            )
        )
    load = os.getloadavg()
    console.print(f"machine load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1/5/15 m)")
    console.print(
        f"real-time factor (tuned recognizer, one thread): {decode_s / audio_s:.3f} "
        f"({decode_s:.1f} s for {audio_s:.1f} s of audio; on the decoding thread's CPU clock "
        f"{decode_cpu_s / audio_s:.3f}, what a core of its own would take) each utterance alone; "
        f"{sum(sessions['overall']['decode_s']) / sum(sessions['overall']['audio_s']):.3f} "
        "in the sessions, with the adaptation's work"
    )
    console.print(
        "best = the tuned recognizer's phrase is right; accepted = right and above the "
        f"confidence threshold {recognizer.config.min_confidence}; accepted wrong = a wrong phrase "
        "got through (would become a wrong reward or action); plain JSGF = the baseline grammar "
        "at default settings; no keywords = pocketsphinx alone (the keyword classifier off), "
        "decoded again where the classifier had a say."
    )


if __name__ == "__main__":
    main()
