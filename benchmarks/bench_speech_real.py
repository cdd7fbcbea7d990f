"""The recognizer on real people: ``shared/speech-real``, split by speaker (``speech.real``).

Each clip is heard alone, with no enrolment, by the default recognizer (``teachrl hear FILE``).
Prints, for one side of the split: per word and per source, the share accepted and right,
accepted but wrong and rejected; the out-of-vocabulary words rejected (and what the others
became); the real-time factor. ``--stages`` decodes the same clips with each recognition stage
turned off or changed in turn (what docs/voice.md decides on); ``--enrolment`` measures what
enrolment buys for the speakers with several clips.

    .venv/bin/python benchmarks/bench_speech_real.py                  # held-out speakers
    .venv/bin/python benchmarks/bench_speech_real.py --split tuning   # tuning speakers
    .venv/bin/python benchmarks/bench_speech_real.py --split tuning --stages
    .venv/bin/python benchmarks/bench_speech_real.py --baseline   # and pocketsphinx alone
    .venv/bin/python benchmarks/bench_speech_real.py --cache /tmp/real.json  # reuse decodes
    .venv/bin/python benchmarks/bench_speech_real.py --enrolment   # enrolment, held-out speakers
    .venv/bin/python benchmarks/bench_speech_real.py --split tuning --enrolment \
        --keyword-folds /tmp/kw_folds   # the same on tuning speakers, each heard by the
                                        # classifier fold that never saw it

Every run on the held-out speakers is a look at them: docs/voice.md counts each.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from teachrl.core.vocabulary import Vocabulary
from teachrl.experiments.metrics import ratio_interval
from teachrl.speech.keywords import fold_of
from teachrl.speech.real import RealClip, default_root, load_real, select, stray_sample
from teachrl.speech.recognizer import Recognizer, RecognizerConfig
from teachrl.storage.vocabulary import load_vocabulary

#: Recognition stages measured on real speech (``--stages``): the default recognizer with one
#: stage off or changed.
STAGES: dict[str, dict[str, Any]] = {
    "default": {},
    "no keyword classifier (pocketsphinx alone)": {"keywords": False},
    "no noise floor (dither)": {"dither_dbfs": -math.inf},
    "no silence trimming": {"trim_silence": False},
    "no warped second decodes": {"warps": ()},
    "no n-best rescoring (and no warps)": {"rescore": False, "warps": ()},
    "no accent variants": {"phone_variants": ()},
    "phone loop at lw 6.5 (the model's)": {"phone_loop_lw": 6.5},
}


def config_key(config: RecognizerConfig) -> str:
    """A short key of a recognizer configuration, for the decode cache."""
    return hashlib.sha256(repr(config).encode()).hexdigest()[:16]


def decode(
    recognizer: Recognizer, clips: Iterable[RealClip], cache: dict[str, Any]
) -> list[dict[str, Any]]:
    """Each clip heard alone: best phrase, accepted text, confidence, evidence and timings
    (from ``cache`` when this configuration already heard that file)."""
    key = config_key(recognizer.config)
    out = []
    for clip in clips:
        k = f"{key}:{clip.path}"
        if k not in cache:
            r = recognizer.recognize_file(clip.path)
            cache[k] = {
                "best": r.best,
                "text": r.text,
                "confidence": r.confidence,
                "evidence": dict(r.evidence),
                "duration": r.duration,
                "decode_s": r.decode_seconds,
                "decode_cpu_s": r.decode_cpu_seconds,
            }
        out.append({**cache[k], "word": clip.text, "source": clip.source, "speaker": clip.speaker})
    return out


def speaker_intervals(
    rows_in: list[dict[str, Any]], rows_out: list[dict[str, Any]], level: float = 0.9
) -> dict[str, tuple[float, float | None, float | None]]:
    """Accepted and right, accepted but wrong (of the in-vocabulary clips) and rejected (of the
    out-of-vocabulary ones), each with its ``level`` interval over speakers: the speakers are
    drawn again with replacement, each with all of their clips (``ratio_interval`` of their
    counts), since one speaker's clips are not independent of each other.

    >>> said = [{"speaker": s, "word": "up", "text": t} for s, t in
    ...         [("a", "up"), ("a", "up"), ("b", None), ("b", "down")]]
    >>> stray = [{"speaker": "a", "text": None}, {"speaker": "c", "text": "good"}]
    >>> {k: v[0] for k, v in speaker_intervals(said, stray).items()}
    {'accepted and right': 0.5, 'accepted but wrong': 0.25, 'out-of-vocabulary rejected': 0.5}
    """
    tests: dict[str, tuple[list[dict[str, Any]], Callable[[dict[str, Any]], bool]]] = {
        "accepted and right": (rows_in, lambda r: r["text"] == r["word"]),
        "accepted but wrong": (rows_in, lambda r: r["text"] not in (None, r["word"])),
        "out-of-vocabulary rejected": (rows_out, lambda r: r["text"] is None),
    }
    out = {}
    for name, (rows, hit) in tests.items():
        # The speakers with clips of this kind: one without any would be an empty cluster.
        speakers = sorted({r["speaker"] for r in rows})
        hits = [sum(hit(r) for r in rows if r["speaker"] == s) for s in speakers]
        clips = [sum(r["speaker"] == s for r in rows) for s in speakers]
        out[name] = (sum(hits) / max(sum(clips), 1), *ratio_interval(hits, clips, level))
    return out


def intervals_line(what: str, rows_in: list[dict[str, Any]], rows_out: list[dict[str, Any]]) -> str:
    """One line of :func:`speaker_intervals`' figures and intervals."""

    def bound(b: float | None) -> str:
        return "?" if b is None else f"{b:.1%}"

    spread = speaker_intervals(rows_in, rows_out)
    return (
        f"90% intervals over speakers{what}, each drawn again with all their clips: "
        + "; ".join(f"{k} {v:.1%} ({bound(lo)}–{bound(hi)})" for k, (v, lo, hi) in spread.items())
    )


def in_vocabulary_counts(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Shares of in-vocabulary clips: best phrase right, accepted and right, accepted but wrong,
    rejected."""
    n = max(len(rows), 1)
    return {
        "n": len(rows),
        "best": sum(r["best"] == r["word"] for r in rows) / n,
        "accepted": sum(r["text"] == r["word"] for r in rows) / n,
        "wrong": sum(r["text"] not in (None, r["word"]) for r in rows) / n,
        "rejected": sum(r["text"] is None for r in rows) / n,
    }


def rtf(rows: list[dict[str, Any]], key: str = "decode_s") -> float:
    """Decode seconds per second of audio (``decode_cpu_s``: CPU seconds of the decoding
    thread, what a core of its own would take; nan for decodes cached without them)."""
    if any(key not in r for r in rows):
        return float("nan")
    return sum(r[key] for r in rows) / max(sum(r["duration"] for r in rows), 1e-9)


def rtfs(rows: list[dict[str, Any]]) -> list[str]:
    """The real-time factor on the wall clock and on the decoding thread's CPU clock."""
    return [f"{rtf(rows):.3f}", f"{rtf(rows, 'decode_cpu_s'):.3f}"]


def word_table(title: str, groups: Mapping[str, list[dict[str, Any]]]) -> Table:
    """A row per group of in-vocabulary clips."""
    table = Table(title=title)
    table.add_column("")
    for col in (
        "n",
        "best",
        "accepted and right",
        "accepted but wrong",
        "rejected",
        "RTF",
        "CPU RTF",
    ):
        table.add_column(col, justify="right")
    for name, rows in groups.items():
        c = in_vocabulary_counts(rows)
        table.add_row(
            name,
            str(c["n"]),
            *(f"{c[k]:.1%}" for k in ("best", "accepted", "wrong", "rejected")),
            *rtfs(rows),
            style="bold" if name == "overall" else None,
        )
    return table


def oov_table(title: str, rows: list[dict[str, Any]], vocabulary: Vocabulary) -> Table:
    """Out-of-vocabulary clips per source: rejected, and what the accepted ones became."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[r["source"]].append(r)
        groups["overall"].append(r)
    table = Table(title=title)
    table.add_column("source")
    for col in ("n", "rejected", "-> reward", "-> command", "-> control", "RTF", "CPU RTF"):
        table.add_column(col, justify="right")
    for name, group in groups.items():
        kinds = [vocabulary.lookup(r["text"]).kind.value for r in group if r["text"] is not None]
        n = len(group)
        table.add_row(
            name,
            str(n),
            f"{sum(r['text'] is None for r in group) / n:.1%}",
            *(f"{kinds.count(k) / n:.1%}" for k in ("qualifier", "command", "control")),
            *rtfs(group),
            style="bold" if name == "overall" else None,
        )
    return table


def fold_weights(folds: Path | None, speaker: str, of: int = 3) -> Path | None:
    """The keyword classifier that never saw ``speaker``: the fold model of
    ``train_keywords.py --folds 3 --fold-dir DIR`` that left it out (None: the shipped one)."""
    if folds is None:
        return None
    return folds / f"fold{fold_of(speaker, of)}.npz"


def enrolment_rows(
    vocabulary: Vocabulary,
    clips: list[RealClip],
    stray: list[RealClip],
    config: RecognizerConfig | None = None,
    *,
    enrol: bool = True,
    folds: Path | None = None,
    cache: dict[str, Any] | None = None,
    min_clips: int = 6,
) -> list[dict[str, Any]]:
    """For each speaker with at least ``min_clips`` in-vocabulary clips: enrol on half of them
    (every other clip in file order), hear the other half (``kind`` ``said``), the speaker's
    own out-of-vocabulary clips (``own``) and 16 other speakers' (``other``,
    ``real.stray_sample``), then the other way round; the recognizer adapts as the default
    does (supervised on the enrolment, then unsupervised). ``enrol`` False hears the same clips
    each alone with no enrolment (the recognizer with ``adaptation`` off, decodes cached in
    ``cache``). ``folds``: each speaker heard by the fold model of the classifier that never
    saw it, and other speakers' stray clips drawn from that fold alone (tuning speakers)."""
    from teachrl.speech.audio import read_wav

    by_speaker: dict[str, list[RealClip]] = defaultdict(list)
    for clip in clips:
        by_speaker[clip.speaker].append(clip)
    base = config or RecognizerConfig()
    recognizers: dict[Path | None, Recognizer] = {}
    out = []
    for speaker, group in sorted(by_speaker.items()):
        if len(group) < min_clips:
            continue
        weights = fold_weights(folds, speaker)
        if weights not in recognizers:
            cfg = replace(base, keyword_weights=weights)
            recognizers[weights] = Recognizer(
                vocabulary, cfg if enrol else replace(cfg, adaptation=None)
            )
        recognizer = recognizers[weights]
        pool = [c for c in stray if fold_weights(folds, c.speaker) == weights]
        group = sorted(group, key=lambda c: str(c.path))
        for half in (0, 1):
            heard = (
                [("said", c) for c in group[1 - half :: 2]]
                + [("own", c) for c in stray if c.speaker == speaker]
                + [("other", c) for c in stray_sample(speaker, half, pool)]
            )
            if not enrol:
                rows = decode(recognizer, [c for _, c in heard], cache if cache is not None else {})
                out += [{**r, "kind": kind} for (kind, _), r in zip(heard, rows, strict=True)]
                continue
            recognizer.reset_speaker()
            for clip in group[half::2]:
                audio = read_wav(clip.path)
                recognizer.enroll(audio.samples, audio.rate, clip.text)
            recognizer.finish_enrolment()
            for kind, clip in heard:
                r = recognizer.recognize_file(clip.path)
                out.append(
                    {
                        "kind": kind,
                        "best": r.best,
                        "text": r.text,
                        "word": clip.text,
                        "speaker": speaker,
                        "duration": r.duration,
                        "decode_s": r.decode_seconds,
                        "decode_cpu_s": r.decode_cpu_seconds,
                    }
                )
    return out


def enrolment_table(title: str, groups: Mapping[str, list[dict[str, Any]]]) -> Table:
    """A row per way of hearing enrolled speakers: their words (best phrase, accepted and right,
    accepted but wrong, rejected), their own stray words and other speakers' rejected."""
    table = Table(title=title)
    table.add_column("")
    cols = ("n", "best", "accepted and right", "accepted but wrong", "rejected")
    for col in (*cols, "own stray rejected", "others' stray rejected"):
        table.add_column(col, justify="right")
    for name, rows in groups.items():
        c = in_vocabulary_counts([r for r in rows if r["kind"] == "said"])
        own = [r["text"] is None for r in rows if r["kind"] == "own"]
        other = [r["text"] is None for r in rows if r["kind"] == "other"]
        table.add_row(
            name,
            str(c["n"]),
            *(f"{c[k]:.1%}" for k in ("best", "accepted", "wrong", "rejected")),
            f"{np.mean(own):.1%} of {len(own)}",
            f"{np.mean(other):.1%} of {len(other)}",
        )
    return table


def main() -> None:
    """Decode the chosen side of the split and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", choices=("held-out", "tuning"), default="held-out")
    parser.add_argument("--root", type=Path, default=None, help="the speech-real directory")
    parser.add_argument("--stages", action="store_true", help="each stage off in turn")
    parser.add_argument(
        "--baseline",
        action="store_true",
        help="also pocketsphinx alone (the keyword classifier off), in the same run",
    )
    parser.add_argument("--cache", type=Path, default=None, help="a JSON file of decodes")
    parser.add_argument(
        "--enrolment", action="store_true", help="what enrolment buys (speakers with 6+ clips)"
    )
    parser.add_argument(
        "--enrolment-pocketsphinx-only",
        action="store_true",
        help="with --enrolment, also enrolment that adapts pocketsphinx alone (not the classifier)",
    )
    parser.add_argument(
        "--keyword-folds",
        type=Path,
        default=None,
        help="the fold models of train_keywords.py --folds 3 --fold-dir DIR: with --split "
        "tuning --enrolment, each tuning speaker is heard by the one that never saw it",
    )
    parser.add_argument(
        "--phrase-confidence",
        type=float,
        default=None,
        metavar="BAR",
        help="also the recognizer with RecognizerConfig.keyword_phrase_confidence at BAR",
    )
    args = parser.parse_args()
    if args.phrase_confidence is not None and not 0 <= args.phrase_confidence <= 1:
        parser.error("--phrase-confidence must be between 0 and 1")
    root = args.root or default_root()
    if root is None:
        raise SystemExit("error: no shared/speech-real found: pass --root DIR")
    vocab = load_vocabulary()
    clips = load_real(root)
    inside = select(clips, args.split, vocab.phrases, inside=True)
    outside = select(clips, args.split, vocab.phrases, inside=False)
    cache: dict[str, Any] = {}
    if args.cache is not None and args.cache.is_file():
        cache = json.loads(args.cache.read_text())
    console = Console(width=120)
    console.print(
        f"{args.split} speakers: {len({c.speaker for c in inside + outside})}; "
        f"{len(inside)} in-vocabulary clips, {len(outside)} out-of-vocabulary"
    )
    stages = STAGES if args.stages else {"default": {}}
    if args.baseline and not args.stages:
        stages = {k: STAGES[k] for k in ("default", "no keyword classifier (pocketsphinx alone)")}
    if args.phrase_confidence is not None:
        bar = args.phrase_confidence
        stages = {
            **stages,
            f"unknown phrases at confidence {bar:g}": {"keyword_phrase_confidence": bar},
        }
    summary: dict[str, list[str]] = {}
    t0 = time.perf_counter()
    for name, change in stages.items():
        recognizer = Recognizer(vocab, replace(RecognizerConfig(adaptation=None), **change))
        rows_in = decode(recognizer, inside, cache)
        rows_out = decode(recognizer, outside, cache)
        if args.cache is not None:
            args.cache.write_text(json.dumps(cache))
        c = in_vocabulary_counts(rows_in)
        rejected = np.mean([r["text"] is None for r in rows_out])
        summary[name] = [
            *(f"{c[k]:.1%}" for k in ("best", "accepted", "wrong")),
            f"{rejected:.1%}",
            *rtfs(rows_in + rows_out),
        ]
        if name != "default":
            continue
        by_word: dict[str, list[dict[str, Any]]] = defaultdict(list)
        by_source: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for r in rows_in:
            by_word[r["word"]].append(r)
            by_source[r["source"]].append(r)
        console.print(
            word_table(
                f"Real {args.split} speakers, in-vocabulary words, each clip alone",
                {**dict(sorted(by_word.items())), "overall": rows_in},
            )
        )
        console.print(word_table("The same per source", dict(by_source)))
        console.print(oov_table(f"Out-of-vocabulary words ({args.split})", rows_out, vocab))
        console.print(intervals_line("", rows_in, rows_out))
    if args.enrolment:
        if args.split == "tuning" and args.keyword_folds is None:
            raise SystemExit(
                "error: --split tuning --enrolment needs --keyword-folds DIR (the shipped "
                "classifier was trained on the tuning speakers)"
            )
        folds = args.keyword_folds if args.split == "tuning" else None
        plain = enrolment_rows(vocab, inside, outside, enrol=False, folds=folds, cache=cache)
        if args.cache is not None:
            args.cache.write_text(json.dumps(cache))
        rows = {"no enrolment, each clip alone": plain}
        if args.enrolment_pocketsphinx_only:
            config = RecognizerConfig(keyword_enrolment=0.0, keyword_enrolled_acceptance=False)
            rows["enrolment adapting pocketsphinx alone"] = enrolment_rows(
                vocab, inside, outside, config, folds=folds
            )
        rows["enrolment, the un-enrolled thresholds (default)"] = enrolment_rows(
            vocab, inside, outside, folds=folds
        )
        accepting = RecognizerConfig(keyword_enrolled_acceptance=True)
        rows["enrolment with enrolled acceptance"] = enrolment_rows(
            vocab, inside, outside, accepting, folds=folds
        )
        speakers = {r["speaker"] for r in plain if r["kind"] == "said"}
        console.print(
            enrolment_table(
                f"Enrolment: {len(speakers)} {args.split} speakers with 6+ in-vocabulary clips, "
                "enrolled on half of their clips, heard on the other half (and back), their "
                "own stray words and 16 other speakers' each time",
                rows,
            )
        )
        enrolled = rows["enrolment, the un-enrolled thresholds (default)"]
        said, own = ([r for r in enrolled if r["kind"] == k] for k in ("said", "own"))
        console.print(
            intervals_line(" after enrolment (default; stray words: their own)", said, own)
        )
    if len(stages) > 1:
        table = Table(title=f"Recognition stages on real {args.split} speakers")
        table.add_column("recognizer")
        for col in (
            "best",
            "accepted and right",
            "accepted but wrong",
            "OOV rejected",
            "RTF",
            "CPU RTF",
        ):
            table.add_column(col, justify="right")
        for name, cells in summary.items():
            table.add_row(name, *cells)
        console.print(table)
    load = os.getloadavg()
    console.print(
        f"machine load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1/5/15 min) on "
        f"{os.cpu_count()} cores: the real-time factors (RTF) are for that load; the CPU RTF "
        "counts only the decoding thread's CPU time, what a core of its own would take"
    )
    console.print(
        f"({time.perf_counter() - t0:.0f} s) targets on held-out speakers: >= 90% accepted and "
        "right, <= 3% accepted but wrong, >= 90% of out-of-vocabulary words rejected, RTF <= 0.1"
    )


if __name__ == "__main__":
    main()
