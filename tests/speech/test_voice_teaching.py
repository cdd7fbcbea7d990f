"""The speech teacher (injected audio), the speech channel and ``teachrl hear``."""

from __future__ import annotations

import dataclasses
import json
import threading

import numpy as np
import pytest
from checks import assert_one_line_error
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.core.vocabulary import MeaningKind, Vocabulary
from teachrl.speech.audio import write_wav
from teachrl.speech.channel import ChannelConfig, SpeechChannel
from teachrl.speech.corpus import CorpusItem, spoken_stream, synthesize
from teachrl.speech.recognizer import Recognition
from teachrl.teachers.protocol import StepView
from teachrl.teachers.speech import SpeechTeacher


def _stream(phrases: list[str]) -> list[bytes]:
    """The phrases as a microphone would deliver them, in 0.1 s PCM chunks at 16 kHz."""
    pcm = spoken_stream(phrases)
    return [pcm[i : i + 3200] for i in range(0, len(pcm), 3200)]


def _view(time: float) -> StepView:
    return StepView(0, 3, time, None, frozenset(), None, 0.0)  # type: ignore[arg-type]


def test_speech_teacher_queues_events_from_injected_audio(vocabulary: Vocabulary) -> None:
    heard: list[Recognition] = []
    teacher = SpeechTeacher(
        vocabulary, on_heard=heard.append, audio_source=_stream(["terrible", "move upwards"])
    )
    with teacher:
        teacher.wait(timeout=30)
        events = teacher.poll(_view(4.5))
    assert teacher.error is None
    assert [e.text for e in events] == ["terrible", "move upwards"]
    assert len(heard) == 2
    first, second = events
    assert first.source == "speech" and first.time == 4.5
    assert first.meaning is not None and first.meaning.kind is MeaningKind.QUALIFIER
    assert second.meaning is not None and str(second.meaning.command) == "move(up)"
    assert 0.5 <= first.confidence <= 1.0 and 0.5 <= first.intensity <= 2.0
    assert "loudness" in first.extra and first.extra["nbest"][0] == "terrible"
    assert teacher.poll(_view(5.0)) == []  # drained


def test_speech_teacher_close_stops_an_endless_source(vocabulary: Vocabulary) -> None:
    def endless():  # type: ignore[no-untyped-def]
        while True:
            yield b"\x00" * 3200

    teacher = SpeechTeacher(vocabulary, audio_source=endless())
    teacher.open()
    teacher.close()
    assert not any(
        t.name.startswith("Thread") and t.is_alive()
        for t in threading.enumerate()
        if t is not threading.current_thread() and t.daemon
    )


def test_speech_channel_transmits_and_caches(vocabulary: Vocabulary) -> None:
    channel = SpeechChannel(vocabulary, ChannelConfig(voices=("en-us",), speeds=(160,)))
    rng = np.random.default_rng(0)
    heard = channel.transmit("excellent", rng)
    assert heard.text == "excellent" and heard.meaning is not None
    assert heard.meaning.reward == 50 and (heard.voice, heard.speed) == ("en-us", 160)
    again = channel.transmit("excellent", rng)
    assert again == heard and channel.cache_size == 1


def test_speech_channel_noise_is_deterministic(vocabulary: Vocabulary) -> None:
    cfg = ChannelConfig(voices=("en-us+f2",), speeds=(160,), snrs=(15.0,))
    a = SpeechChannel(vocabulary, cfg).hear("good", "en-us+f2", 160, 15.0)
    b = SpeechChannel(vocabulary, cfg).hear("good", "en-us+f2", 160, 15.0)
    assert a == b
    clean = SpeechChannel(vocabulary, cfg).hear("good", "en-us+f2", 160)
    assert a.confidence != clean.confidence  # the noise is there, and heard


def test_noise_is_added_at_the_asked_signal_to_noise_ratio() -> None:
    from teachrl.speech.corpus import add_noise
    from teachrl.speech.loudness import loudness_dbfs

    clip = synthesize("good", "en-us")
    x = clip.samples.astype(np.float64)
    for snr in (20.0, 10.0):
        noisy = add_noise(clip.samples, snr, np.random.default_rng(1))
        noise = noisy.astype(np.float64) - x
        measured = loudness_dbfs(clip.samples, 16000) - 20 * np.log10(noise.std())
        assert abs(measured - snr) < 0.5, (snr, measured)
        assert np.array_equal(noisy, add_noise(clip.samples, snr, np.random.default_rng(1)))


def test_cli_hear_json(corpus: list[CorpusItem], sox_file) -> None:  # type: ignore[no-untyped-def]
    item = next(i for i in corpus if i.phrase == "stop" and i.voice == "en-us")
    stereo = sox_file(item.path, "stop44.wav", "-r", "44100", "-c", "2")
    result = CliRunner().invoke(app, ["hear", str(stereo), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert {"text", "kind", "reward", "command", "confidence", "loudness"} <= set(data)
    assert (data["text"], data["kind"]) == ("stop", "control")
    result = CliRunner().invoke(app, ["hear", str(stereo), "--json", "--min-confidence", "1"])
    assert json.loads(result.output)["text"] is None


def test_cli_hear_phrase_confidence(corpus: list[CorpusItem]) -> None:
    """--phrase-confidence: an isolated "good" (not a word of the keyword classifier) needs
    that confidence; "stop" (one of its words) does not; a bar outside 0..1 is one line."""
    good, stop = (
        str(next(i for i in corpus if i.phrase == p and i.voice == "en-us").path)
        for p in ("good", "stop")
    )
    heard = json.loads(CliRunner().invoke(app, ["hear", good, "--json"]).output)
    assert heard["text"] == "good" and heard["confidence"] < 1.0
    strict = ["--json", "--phrase-confidence", "1"]
    assert json.loads(CliRunner().invoke(app, ["hear", good, *strict]).output)["text"] is None
    assert json.loads(CliRunner().invoke(app, ["hear", stop, *strict]).output)["text"] == "stop"
    result = CliRunner().invoke(app, ["hear", good, "--phrase-confidence", "1.5"])
    assert (
        result.exit_code == 2
        and "--phrase-confidence 1.5: a confidence must be from 0 to 1" in result.output
    )
    assert "Traceback" not in result.output


def test_cli_hear_bad_file_is_one_line(tmp_path) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "x.wav"
    bad.write_bytes(b"hello")
    result = CliRunner().invoke(app, ["hear", str(bad)])
    assert_one_line_error(result.exit_code, result.output, "not a readable PCM WAV")


def test_cli_hear_with_own_vocabulary(tmp_path) -> None:  # type: ignore[no-untyped-def]
    vocab = tmp_path / "v.toml"
    vocab.write_text('[[entry]]\nphrase = "banana"\nkind = "qualifier"\nreward = 7\n')
    a = synthesize("banana", "en-us")
    write_wav(tmp_path / "b.wav", a.samples, a.rate)
    result = CliRunner().invoke(
        app, ["hear", str(tmp_path / "b.wav"), "--json", "--vocabulary", str(vocab)]
    )
    data = json.loads(result.output)
    assert data["best"] == data["text"] == "banana"  # heard, and accepted (confidence 0.96)
    assert data["reward"] == 7.0 and data["kind"] == "qualifier"


@pytest.mark.parametrize("snr", [20.0])
def test_mild_noise_is_still_recognized(vocabulary: Vocabulary, snr: float) -> None:
    channel = SpeechChannel(vocabulary, ChannelConfig(voices=("en-us",), speeds=(160,)))
    phrases = ["goal", "excellent", "move forward", "turn to your left", "open the hand", "undo"]
    right = [channel.hear(p, "en-us", 160, snr).text == p for p in phrases]
    assert np.mean(right) >= 0.8, right


def test_speech_channel_speaks_with_real_held_out_voices(vocabulary: Vocabulary) -> None:
    from teachrl.speech.real import default_root, speaker_split

    if default_root() is None:
        pytest.skip("shared/speech-real is not beside the repository")
    channel = SpeechChannel(vocabulary, ChannelConfig(voices=("en-us",), speeds=(160,)))
    assert set(channel.real) == {"up", "down", "left", "right", "stop", "forward", "backward"}
    rng = np.random.default_rng(0)
    heard = channel.transmit("up", rng)
    assert heard.voice.startswith("real:") and heard.speed == 0
    assert speaker_split(heard.voice.split(":", 1)[1]) == "held-out"
    # The qualifiers have no recordings: synthesized.
    assert channel.transmit("excellent", rng).voice == "en-us"
    off = SpeechChannel(
        vocabulary, ChannelConfig(voices=("en-us",), speeds=(160,), real_voices=False)
    )
    assert off.real == {} and off.transmit("up", rng).voice == "en-us"


def test_phrase_confidence_reaches_the_recognizer_of_teach_and_of_the_console(
    vocabulary: Vocabulary, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--phrase-confidence`` (hear's, and now teach's and the console's) sets the recognizer
    they teach with; without it the recognizer's default (off) stands."""
    import teachrl.cli.teaching as teaching
    import teachrl.console.server as server
    from teachrl.console.hearing import ConsoleHearing
    from teachrl.session.terminal import _speech_teacher

    seen: dict[str, object] = {}

    def keep(name: str):  # type: ignore[no-untyped-def]
        def instead(*args: object) -> None:  # the command's config, not a session
            seen[name] = args[0] if name == "teach" else args[1]
            raise SystemExit(0)

        return instead

    monkeypatch.setattr(teaching, "require_terminal", lambda what: None)
    monkeypatch.setattr(teaching, "teach", keep("teach"))
    monkeypatch.setattr(server, "serve", keep("serve"))
    runner = CliRunner()
    runner.invoke(app, ["teach", "--voice", "--phrase-confidence", "0.7", "--demos", "0"])
    runner.invoke(app, ["console", "--phrase-confidence", "0.6", "--no-browser"])
    teach_config, serve_config = seen["teach"], seen["serve"]
    assert teach_config.phrase_confidence == 0.7  # type: ignore[attr-defined]
    assert serve_config.phrase_confidence == 0.6  # type: ignore[attr-defined]

    def strictness(recognizer) -> float:  # type: ignore[no-untyped-def]
        return float(recognizer.config.keyword_phrase_confidence)

    assert strictness(_speech_teacher(vocabulary, print, None, 0.7).recognizer) == 0.7
    assert strictness(_speech_teacher(vocabulary, print).recognizer) == 0.0
    assert strictness(ConsoleHearing(phrase_confidence=0.6).recognizer()) == 0.6
    assert strictness(ConsoleHearing().recognizer()) == 0.0
    # And the commands' configs reach them: teach's session builds its speech teacher with
    # it (stopped there: no microphone here), the console's server its hearing.
    import teachrl.session.terminal as terminal
    from teachrl.console.worker import ConsoleConfig

    built: list[object] = []

    def speech_teacher(*args: object) -> None:
        built.append(args[3])
        raise SystemExit(0)

    monkeypatch.setattr(terminal, "_speech_teacher", speech_teacher)
    with pytest.raises(SystemExit):
        terminal.teach(dataclasses.replace(teach_config, record=False))  # type: ignore[type-var]
    assert built == [0.7]
    hearing = server.ConsoleServer(ConsoleConfig(record=False), serve_config).hearing  # type: ignore[arg-type]
    assert strictness(hearing.recognizer()) == 0.6
