"""Enrolment: the teacher says each phrase of the vocabulary when prompted, and the recognizer
adapts to those labelled utterances (supervised), before any teaching.

Today's adaptation (``adaptation``) learns unsupervised from what the recognizer accepted, so it
cannot learn a voice it mishears from the start. Enrolment gives it the truth: every utterance
is aligned to the phrase that was asked for, the model is refitted on them
(``Recognizer.finish_enrolment``) and the statistics are saved as the speaker profile, which
``teachrl hear --speaker`` and ``teach --voice --speaker`` then start from.

Utterances come from the microphone (``teachrl hear --enroll --speaker me.npz``: a prompt per
phrase) or from recordings (``--enroll-from DIR``: ``DIR/<phrase>/*.wav``, the phrase's words
joined by spaces, ``-`` or ``_``; the layout of ``shared/speech-real``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from teachrl.errors import UserError
from teachrl.speech.audio import MODEL_RATE, pcm16_to_float, read_wav
from teachrl.speech.recognizer import Recognizer


@dataclass
class EnrolmentReport:
    """What an enrolment took in.

    Attributes:
        used: utterances aligned and learned from, per phrase.
        failed: utterances that could not be aligned to their phrase (silent, cut, another
            phrase), per phrase.
    """

    used: dict[str, int] = field(default_factory=dict)
    failed: dict[str, int] = field(default_factory=dict)
    stopped: bool = False
    """Stopped (Ctrl-C) before the last prompt: the profile holds what was said until then."""

    @property
    def utterances(self) -> int:
        """How many utterances were learned from."""
        return sum(self.used.values())

    def describe(self) -> str:
        """One line for people."""
        failed = sum(self.failed.values())
        return f"enrolled {self.utterances} utterances of {len(self.used)} phrases" + (
            f" ({failed} could not be aligned to their phrase and were skipped)" if failed else ""
        )


def _add(report: EnrolmentReport, phrase: str, ok: bool) -> None:
    book = report.used if ok else report.failed
    book[phrase] = book.get(phrase, 0) + 1


def _finish(recognizer: Recognizer, report: EnrolmentReport) -> EnrolmentReport:
    if not recognizer.finish_enrolment():
        raise UserError(
            "enrolment heard nothing it could learn from: speak each phrase clearly when "
            "prompted (or check the recordings)"
        )
    return report


def phrase_files(directory: str | Path, phrases: Iterable[str]) -> dict[str, list[Path]]:
    """The WAV files of each phrase under ``directory`` (``<phrase>/*.wav``, the words joined
    by a space, ``-`` or ``_``); phrases with no folder are left out.

    Raises:
        UserError: ``directory`` is not a directory, or holds no phrase's folder.
    """
    root = Path(directory)
    if not root.is_dir():
        raise UserError(f"--enroll-from {root}: not a directory")
    found: dict[str, list[Path]] = {}
    for phrase in phrases:
        for name in {phrase, phrase.replace(" ", "-"), phrase.replace(" ", "_")}:
            if (root / name).is_dir():
                found.setdefault(phrase, []).extend(sorted((root / name).glob("*.wav")))
    if not any(found.values()):
        raise UserError(
            f"--enroll-from {root}: no folder named after a phrase of the vocabulary with WAV "
            "files in it (e.g. up/1.wav, move-down/1.wav)"
        )
    return {p: files for p, files in found.items() if files}


def stray_folders(directory: str | Path, phrases: Iterable[str]) -> list[str]:
    """The folders under ``directory`` that name no phrase (a misspelt ``move_foward``), which
    :func:`phrase_files` leaves out."""
    names = {n for p in phrases for n in (p, p.replace(" ", "-"), p.replace(" ", "_"))}
    root = Path(directory)
    return sorted(d.name for d in root.iterdir() if d.is_dir() and d.name not in names)


def enroll_recordings(
    recognizer: Recognizer,
    recordings: Iterable[tuple[str, Path]],
    progress: Callable[[str, bool], None] | None = None,
) -> EnrolmentReport:
    """Enrol from (phrase, WAV file) pairs; ``progress`` is told each phrase and whether its
    utterance was learned from."""
    report = EnrolmentReport()
    for phrase, path in recordings:
        audio = read_wav(path)
        ok = recognizer.enroll(audio.samples, audio.rate, phrase)
        _add(report, phrase, ok)
        if progress is not None:
            progress(phrase, ok)
    return _finish(recognizer, report)


def enroll_live(
    recognizer: Recognizer,
    utterances: Iterator[bytes],
    prompt: Callable[[str], None],
    repeat: int = 1,
    rate: int = MODEL_RATE,
) -> EnrolmentReport:
    """Enrol from a live stream: ``prompt`` asks for each phrase ``repeat`` times, and the next
    utterance of ``utterances`` (16-bit PCM at ``rate``, as ``microphone.segment_utterances``
    cuts them) is taken as that phrase.

    A Ctrl-C after some utterances were learned ends the enrolment there, keeping them (the
    report says ``stopped``): a person's minutes of speaking are not thrown away, and the
    profile goes on adapting as they teach.

    Raises:
        UserError: the stream ended before every phrase was said.
        KeyboardInterrupt: Ctrl-C before any utterance was learned.
    """
    report = EnrolmentReport()
    try:
        for _ in range(repeat):
            for phrase in recognizer.vocabulary.phrases:
                prompt(phrase)
                pcm = next(utterances, None)
                if pcm is None:
                    raise UserError(
                        f"the audio ended before {phrase!r} was said: enrolment needs every phrase"
                    )
                _add(report, phrase, recognizer.enroll(pcm16_to_float(pcm), rate, phrase))
    except KeyboardInterrupt:
        if not report.utterances:
            raise
        report.stopped = True
    return _finish(recognizer, report)
