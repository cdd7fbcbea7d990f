"""``teachrl hear``: recognize spoken feedback (a recording, a raw stream or the microphone) and
say what it means."""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from teachrl.cli import app, interrupted, user_errors
from teachrl.cli.validate import check_output_file, check_speaker_file
from teachrl.errors import UserError

PhraseConfidenceOption = Annotated[
    float | None,
    typer.Option(
        help="Stricter on stray words: a short utterance heard as a phrase that the keyword "
        "classifier does not know (a qualifier, a control) needs this confidence (0..1; "
        "default 0: off; 0.7 rejects more stray words, and some qualifiers; docs/voice.md)."
    ),
]
"""``--phrase-confidence``, the same for ``hear``, ``teach --voice`` and the console."""


@app.command("hear")
@user_errors
def hear(
    file: Annotated[
        Path | None,
        typer.Argument(
            help="A WAV recording (8 kHz or more, mono or stereo); with --raw, 16-bit mono PCM, "
            "'-' for standard input."
        ),
    ] = None,
    raw: Annotated[
        bool,
        typer.Option(
            "--raw", help="FILE is a raw PCM stream: cut into utterances, one result each."
        ),
    ] = False,
    rate: Annotated[int, typer.Option(help="Sample rate of --raw input (Hz).")] = 16000,
    mic: Annotated[
        bool,
        typer.Option("--mic", help="Listen on the microphone, one result per utterance (Ctrl-C)."),
    ] = False,
    json_output: Annotated[
        bool, typer.Option("--json", help="Print one JSON object (a line per utterance).")
    ] = False,
    vocabulary: Annotated[
        Path | None, typer.Option(help="Vocabulary TOML file (default: the paper's).")
    ] = None,
    min_confidence: Annotated[
        float | None,
        typer.Option(help="Reject results below this confidence (0..1; default 0.5)."),
    ] = None,
    phrase_confidence: PhraseConfidenceOption = None,
    adapt: Annotated[
        bool,
        typer.Option(
            help="Adapt to the speaker of a stream or the microphone as they speak (after 10, "
            "20 and 40 accepted utterances)."
        ),
    ] = True,
    speaker: Annotated[
        Path | None,
        typer.Option(
            help="A speaker profile file: start adapted to the voice saved there, and keep it "
            "up to date (created once the recognizer has adapted, after 10 accepted "
            "utterances)."
        ),
    ] = None,
    enroll: Annotated[
        bool,
        typer.Option(
            "--enroll",
            help="Enrol a speaker into --speaker FILE: say each phrase when prompted (or give "
            "--enroll-from DIR); the recognizer adapts to them and saves the profile.",
        ),
    ] = False,
    enroll_from: Annotated[
        Path | None,
        typer.Option(
            help="Enrol from recordings instead of the microphone: DIR/<phrase>/*.wav (words "
            "joined by a space, - or _)."
        ),
    ] = None,
    repeat: Annotated[
        int, typer.Option(help="With --enroll on the microphone: times each phrase is asked.")
    ] = 1,
) -> None:
    """Print what was heard and what it means (reward, command or control).

    A WAV FILE gives one result (one per utterance, with its start, when it is longer than 5 s);
    --raw FILE (or --raw - for standard input) and --mic cut a stream into utterances with
    pocketsphinx's Endpointer and print a result, with its start, as each one ends.
    """
    from teachrl.speech.audio import read_wav
    from teachrl.speech.recognizer import LONG_RECORDING, describe, make_recognizer, to_json

    if enroll or enroll_from is not None:
        if not adapt:
            raise UserError("--enroll adapts to the speaker: drop --no-adapt")
        enroll_speaker(vocabulary, speaker, enroll_from, repeat, rate)
        return
    if repeat != 1:  # it would be ignored without a word
        raise UserError("--repeat is for --enroll on the microphone: drop it, or add --enroll")
    if raw and file is None:
        raise UserError("--raw needs a FILE, or - for standard input")
    if mic and file is not None:
        raise UserError(f"give either {file} or --mic, not both")
    if file is None and not mic:
        raise UserError("give a WAV file, --raw FILE (or - for standard input), or --mic")
    if str(file) == "-" and not raw:
        raise UserError("- reads a raw PCM stream from standard input: add --raw")
    check_speaker_file(speaker)
    single = file is not None and not raw
    # One recording is too little to adapt on.
    if speaker is not None and not adapt:
        raise UserError("--speaker needs adaptation: drop --no-adapt")
    recognizer = make_recognizer(
        vocabulary,
        min_confidence,
        adapt=adapt and (not single or speaker is not None),
        speaker=speaker,
        phrase_confidence=phrase_confidence,
    )
    if single:
        assert file is not None
        audio = read_wav(file)
        if audio.duration <= LONG_RECORDING:
            result = recognizer.recognize(audio.samples, audio.rate)
            typer.echo(to_json(result) if json_output else describe(result))
            return
        # A long recording is heard as a stream: a line per utterance, with where it starts.
        heard = recognizer.recognize_recording(audio)
        if not heard:  # with --json on stderr: stdout stays a JSON line per utterance, none
            typer.echo(f"(no speech found in {audio.duration:.1f} s of audio)", err=json_output)
        for start, result in heard:
            show_heard(start, result, json_output)
        return
    from teachrl.speech.microphone import microphone_chunks, read_chunks

    if rate not in (8000, 11025, 16000, 22050, 32000, 44100, 48000):
        raise UserError(f"--rate {rate} is not a common sample rate (e.g. 16000)")
    with contextlib.ExitStack() as stack:
        if mic:
            chunks: Iterator[bytes] = microphone_chunks(rate)
        elif str(file) == "-":
            chunks = read_chunks(sys.stdin.buffer)
        else:
            assert file is not None
            if not file.exists():  # a pipe or /dev/fd/N is no regular file, but is read
                raise UserError(f"{file}: no such file")
            if file.is_dir():
                raise UserError(f"{file}: is a directory; give a raw PCM file, or - for stdin")
            chunks = read_chunks(stack.enter_context(file.open("rb")))
        read, found = [0], 0
        source = "standard input" if str(file) == "-" else str(file)

        def counted(chunks: Iterator[bytes]) -> Iterator[bytes]:
            for chunk in chunks:
                if not read[0] and not mic and chunk[:4] == b"RIFF" and chunk[8:12] == b"WAVE":
                    # Its header would be heard as sound, at whatever rate --rate says.
                    raise UserError(
                        f"{source} is a WAV file: give it without --raw (--raw reads "
                        "headerless 16-bit mono PCM)"
                    )
                read[0] += len(chunk)
                yield chunk

        with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C ends listening, quietly
            for start, result in recognizer.recognize_stream(counted(chunks), rate):
                found += 1
                show_heard(start, result, json_output)
        if read[0] < 2 and not mic:  # as an empty WAV file is: not one sample to hear
            raise UserError(
                f"{source} holds no audio ({read[0]} bytes); give raw 16-bit mono PCM at "
                f"--rate {rate}"
            )
        if not found:  # as for a long recording: a silent stream is said so
            seconds = read[0] / 2 / rate  # 16-bit samples
            typer.echo(f"(no speech found in {seconds:.1f} s of audio)", err=json_output)


def show_heard(start: float, result: Any, json_output: bool) -> None:
    """One utterance of a stream or a long recording, with the second it starts at."""
    from teachrl.speech.recognizer import describe

    if json_output:
        typer.echo(json.dumps({"start": round(start, 2), **result.to_dict()}))
    else:
        typer.echo(f"{start:7.2f} s  {describe(result)}")


def enroll_speaker(
    vocabulary: Path | None,
    speaker: Path | None,
    enroll_from: Path | None = None,
    repeat: int = 1,
    rate: int = 16000,
) -> None:
    """``teachrl hear --enroll --speaker FILE [--enroll-from DIR]`` (and ``teach --voice
    --enroll``): make a speaker profile from prompted (or recorded) phrases."""
    from teachrl.speech.enrolment import (
        enroll_live,
        enroll_recordings,
        phrase_files,
        stray_folders,
    )
    from teachrl.speech.recognizer import make_recognizer

    if speaker is None:
        raise UserError("--enroll needs --speaker FILE: where to save the speaker profile")
    if not 1 <= repeat <= 10:
        raise UserError(f"--repeat must be between 1 and 10, not {repeat}")
    if speaker.exists():
        raise UserError(
            f"{speaker} exists: enrolment makes a new profile (give another --speaker file, "
            "or delete it)"
        )
    check_output_file(speaker, "--speaker")
    recognizer = make_recognizer(vocabulary, adapt=True, speaker=speaker)
    if enroll_from is not None:
        files = phrase_files(enroll_from, recognizer.vocabulary.phrases)
        stray = stray_folders(enroll_from, recognizer.vocabulary.phrases)
        if stray:  # most likely a misspelt phrase: say so, rather than enrol less unseen
            typer.secho(
                f"skipped {len(stray)} folder(s) that name no phrase of the vocabulary: "
                f"{', '.join(stray)}",
                err=True,
                fg="yellow",
            )
        pairs = [(phrase, path) for phrase, paths in files.items() for path in paths]

        def progress(phrase: str, ok: bool) -> None:
            typer.echo(f"  {phrase!r}: {'learned' if ok else 'skipped (could not align)'}")

        report = enroll_recordings(recognizer, pairs, progress)
    else:
        from teachrl.speech.microphone import microphone_chunks, segment_utterances

        if rate not in (8000, 16000, 32000, 48000):
            raise UserError(f"--rate {rate}: the microphone is read at 8, 16, 32 or 48 kHz")
        # microphone_chunks opens it: before the first prompt, a missing one says so at once.
        utterances = segment_utterances(microphone_chunks(rate), rate)
        typer.echo(f"Say each phrase when it is shown ({repeat} time(s) each); Ctrl-C stops.")

        def prompt(phrase: str) -> None:
            typer.echo(f"  say: {phrase}")

        try:
            report = enroll_live(recognizer, utterances, prompt, repeat, rate)
        except KeyboardInterrupt:
            interrupted("enrolment stopped before any phrase was learned, nothing was saved")
        if report.stopped:
            missing = len(recognizer.vocabulary.phrases) - len(report.used)
            rest = f" ({missing} phrase(s) not enrolled: it adapts to them as you teach)"
            interrupted(f"{report.describe()}, saved to {speaker}{rest if missing else ''}")
    typer.echo(f"{report.describe()}; speaker profile saved to {speaker}")
