"""Bad and awkward audio input: streams cut mid-word, long recordings, truncated WAV files and a
missing microphone each give a result or one line, never a traceback or a hang."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.speech.audio import float_to_pcm16, resample, write_wav
from teachrl.speech.corpus import speech_stream, synthesize
from teachrl.speech.microphone import WITHOUT_ONE, audio_error, no_microphone, utterance_spans
from teachrl.speech.recognizer import LONG_RECORDING, Recognizer


def _stream(phrases: list[str], gap: float = 1.0) -> tuple[bytes, list[tuple[int, int]]]:
    clips = [resample(synthesize(p).samples, 22050) for p in phrases]
    x, spans = speech_stream(clips, 16000, np.random.default_rng(0), gap=gap)
    return float_to_pcm16(x), spans


@pytest.mark.parametrize("frames_past_start", [0, 1, 7])
def test_a_stream_that_ends_inside_speech_on_a_frame_boundary(frames_past_start: int) -> None:
    import pocketsphinx

    pcm, spans = _stream(["move upwards"])
    size = pocketsphinx.Endpointer().frame_bytes
    # Cut 0.5 s into the word, exactly on a frame boundary: nothing is left to flush.
    cut = 2 * (spans[0][0] + 8000) + frames_past_start * size
    cut -= cut % size
    cuts = list(utterance_spans([pcm[:cut]]))
    assert len(cuts) == 1
    first, audio = cuts[0]
    assert first < spans[0][0] and first + len(audio) // 2 == cut // 2
    result = CliRunner().invoke(app, ["hear", "--raw", "-", "--json"], input=pcm[:cut])
    assert result.exit_code == 0, result.output
    assert len(result.output.splitlines()) == 1


def test_a_long_recording_is_heard_as_utterances(tmp_path: Path) -> None:
    phrases = ["good", "move down", "terrible", "stop"]
    pcm, spans = _stream(phrases, gap=2.0)
    path = tmp_path / "long.wav"
    path.write_bytes(b"")
    x = np.frombuffer(pcm, "<i2").astype(np.float32) / 32768
    write_wav(path, x, 16000)
    assert len(x) / 16000 > LONG_RECORDING
    result = CliRunner().invoke(app, ["hear", str(path), "--json"])
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.output.splitlines()]
    assert [d["text"] for d in lines] == phrases
    # Each line says where its utterance starts: just ahead of the clip.
    for d, (a, _b) in zip(lines, spans, strict=True):
        assert a / 16000 - 0.6 < d["start"] < a / 16000


def test_long_silence_decodes_in_a_fraction_of_its_length(
    tmp_path: Path, recognizer: Recognizer
) -> None:
    rng = np.random.default_rng(0)
    for name, x in (
        ("silence", np.zeros(60 * 16000, np.float32)),
        ("room noise", rng.normal(0, 1e-3, 60 * 16000).astype(np.float32)),
    ):
        path = tmp_path / f"{name}.wav"
        write_wav(path, x, 16000)
        start = time.perf_counter()
        result = CliRunner().invoke(app, ["hear", str(path)])
        # One search over the whole minute took about 280 s; the stream path a second. The bound
        # is loose because the machine is shared.
        assert time.perf_counter() - start < 20, name
        assert result.exit_code == 0 and "no speech found in 60.0 s" in result.output
    # With --json it is said on stderr (it printed nothing), and stdout holds no line.
    as_json = CliRunner().invoke(app, ["hear", str(path), "--json"])
    assert as_json.exit_code == 0 and as_json.stdout == ""
    assert "no speech found in 60.0 s" in as_json.stderr


def test_a_short_recording_is_still_one_result(recognizer: Recognizer) -> None:
    from teachrl.speech.audio import Audio

    a = synthesize("move down")
    [(start, res)] = recognizer.recognize_recording(Audio(a.samples, a.rate))
    assert start == 0.0 and res.text == "move down"


def _truncate(path: Path, keep: int) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - keep])


@pytest.mark.parametrize("sample_bits", [16, 24])
def test_a_wav_cut_short_is_one_line(tmp_path: Path, sample_bits: int, sox_file) -> None:  # type: ignore[no-untyped-def]
    src = tmp_path / "word.wav"
    a = synthesize("terrible")
    write_wav(src, a.samples, a.rate)
    path = src if sample_bits == 16 else sox_file(src, "b24.wav", "-b", "24")
    _truncate(path, 6000)
    result = CliRunner().invoke(app, ["hear", str(path), "--json"])
    assert result.exit_code == 2
    assert result.output.startswith("error: ") and "cut short" in result.output
    assert len(result.output.strip().splitlines()) == 1 and "Traceback" not in result.output


@pytest.mark.parametrize("rate", [4000, 6000])
def test_a_wav_below_telephone_rate_is_refused(tmp_path: Path, rate: int) -> None:
    # At 4 kHz "good" was heard, confidently, as "goal": the band that tells words apart is gone.
    a = synthesize("good")
    path = tmp_path / "low.wav"
    write_wav(path, resample(a.samples, a.rate, rate), rate)
    result = CliRunner().invoke(app, ["hear", str(path), "--json"])
    assert result.exit_code == 2, result.output
    assert result.output.startswith("error: ") and f"{rate} Hz" in result.output
    assert len(result.output.strip().splitlines()) == 1
    at_8k = tmp_path / "tel.wav"
    write_wav(at_8k, resample(a.samples, a.rate, 8000), 8000)
    heard = CliRunner().invoke(app, ["hear", str(at_8k), "--json"])
    assert heard.exit_code == 0 and json.loads(heard.output)["text"] == "good", heard.output


def test_alsa_chatter_is_dropped_from_a_microphone_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    alsa = [
        "ALSA lib confmisc.c:855:(parse_card) cannot find card '0'",
        "ALSA lib conf.c:5180:(_snd_config_evaluate) function snd_func_card_inum returned error",
        "ALSA lib pcm.c:2666:(snd_pcm_open_noupdate) Unknown PCM default",
    ]
    last = "rec FAIL sox: Sorry, there is no default audio device configured"
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    rec = bin_dir / "rec"
    rec.write_text("#!/bin/sh\n" + "".join(f'echo "{line}" >&2\n' for line in [*alsa, last]))
    rec.chmod(0o755)
    monkeypatch.setitem(sys.modules, "sounddevice", None)
    monkeypatch.setenv("PATH", f"{bin_dir}:{os.environ['PATH']}")
    monkeypatch.delenv("AUDIODEV", raising=False)
    result = CliRunner().invoke(app, ["hear", "--mic"])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        f"error: cannot open the microphone with sox rec: {last}; {no_microphone()}; {WITHOUT_ONE}"
    ]
    assert "connect a microphone (or set AUDIODEV to one)" in no_microphone()
    # With AUDIODEV set, it is that device that did not open: said so, with its name.
    monkeypatch.setenv("AUDIODEV", "hw:5")
    result = CliRunner().invoke(app, ["hear", "--mic"])
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1
    assert "AUDIODEV=hw:5 did not open: set it to a device that records" in result.output
    monkeypatch.delenv("AUDIODEV")
    # teach --voice names its own ways on without one: the keys, the console.
    from teachrl.errors import UserError
    from teachrl.session.terminal import TeachConfig, teach

    with pytest.raises(UserError) as refused:
        teach(TeachConfig(voice=True, demos=0, episodes=1, record=False))
    assert str(refused.value) == (
        f"cannot open the microphone with sox rec: {last}; {no_microphone()}; or teach without "
        "--voice, by keys, or in teachrl console, whose push-to-talk hears the browser's "
        "microphone"
    )
    assert audio_error("\n".join(alsa)) == alsa[-1]  # nothing else said: ALSA's last line
    assert audio_error("") == "no audio"
    # Enrolment opens the microphone before its first prompt: the error is all it says.
    result = CliRunner().invoke(app, ["hear", "--enroll", "--speaker", str(tmp_path / "me.npz")])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        f"error: cannot open the microphone with sox rec: {last}; {no_microphone()}; {WITHOUT_ONE}"
    ]


def test_a_microphone_that_stops_or_has_no_library_is_said_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A microphone unplugged mid-stream ended ``hear --mic`` with exit 0 and nothing said,
    and sounddevice without PortAudio was called "not installed"."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    rec = bin_dir / "rec"  # a second of silence, then the device goes away
    rec.write_text(
        "#!/bin/sh\nhead -c 32000 /dev/zero\necho 'rec FAIL sox: device unplugged' >&2\nexit 1\n"
    )
    rec.chmod(0o755)
    monkeypatch.setitem(sys.modules, "sounddevice", None)
    monkeypatch.setenv("PATH", f"{bin_dir}:{os.environ['PATH']}")
    result = CliRunner().invoke(app, ["hear", "--mic"])
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines() == [
        "error: the microphone stopped: sox rec ended (rec FAIL sox: device unplugged); "
        "connect it again and start again"
    ]
    # sounddevice imports, its PortAudio does not load, and there is no rec either.
    fake = tmp_path / "mods"
    fake.mkdir()
    (fake / "sounddevice.py").write_text("raise OSError('PortAudio library not found')\n")
    monkeypatch.delitem(sys.modules, "sounddevice")
    monkeypatch.syspath_prepend(str(fake))
    monkeypatch.setenv("PATH", str(tmp_path / "nothing"))
    result = CliRunner().invoke(app, ["hear", "--mic"])
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines() == [
        "error: no audio library for the microphone: PortAudio library not found; install "
        "PortAudio (apt-get install libportaudio2) or sox (apt-get install sox), whose rec "
        "records too"
    ]


def test_a_speaker_file_that_cannot_be_used_is_refused_before_any_work(tmp_path: Path) -> None:
    wav = tmp_path / "x.wav"
    write_wav(wav, np.zeros(1600, np.float32), 16000)
    (tmp_path / "junk.npz").write_text("junk")
    for speaker, message in [
        (tmp_path, "is a directory"),
        (Path("/proc/teachrl-me.npz"), "cannot write in /proc"),
        (tmp_path / "junk.npz", "not a teachrl speaker profile"),
        (tmp_path / "x.wav" / "in" / "me.npz", "is not a directory"),
    ]:
        result = CliRunner().invoke(app, ["hear", str(wav), "--speaker", str(speaker)])
        assert result.exit_code == 2, result.output
        assert len(result.output.strip().splitlines()) == 1 and message in result.output
    # One recording adapts to nothing, so nothing is saved: nor is its folder made.
    result = CliRunner().invoke(app, ["hear", str(wav), "--speaker", str(tmp_path / "a/b/me.npz")])
    assert result.exit_code == 0, result.output
    assert not (tmp_path / "a").exists()
