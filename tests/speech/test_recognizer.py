"""The recognizer on synthesized speech: accuracy, rejection, inputs, loudness, vocabulary."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from teachrl.core.vocabulary import Vocabulary, parse_vocabulary
from teachrl.errors import UserError
from teachrl.speech.audio import read_wav, resample, write_wav
from teachrl.speech.corpus import CorpusItem, synthesize
from teachrl.speech.grammar import UnknownWordError
from teachrl.speech.recognizer import Recognizer, RecognizerConfig


def test_accuracy_over_the_whole_vocabulary(
    recognizer: Recognizer, corpus: list[CorpusItem]
) -> None:
    results = [(item, recognizer.recognize_file(item.path)) for item in corpus]
    best = np.mean([r.best == item.phrase for item, r in results])
    accepted = np.mean([r.text == item.phrase for item, r in results])
    wrong = [(item.phrase, r.text) for item, r in results if r.text not in (None, item.phrase)]
    assert best >= 0.9, f"best-hypothesis accuracy {best:.0%}"
    assert accepted >= 0.8, f"accepted accuracy {accepted:.0%}"
    assert len(wrong) <= 0.1 * len(results), wrong
    # Every accepted result carries its meaning.
    for _item, r in results:
        if r.text is not None:
            assert r.meaning is not None and r.meaning.phrase == r.text


def test_plain_meanings_are_reported(recognizer: Recognizer, corpus: list[CorpusItem]) -> None:
    item = next(i for i in corpus if i.phrase == "terrible" and i.voice == "en-us")
    d = recognizer.recognize_file(item.path).to_dict()
    assert {"text", "kind", "reward", "command", "confidence", "loudness"} <= set(d)
    # A clean en-us "terrible" is heard and accepted: its meaning must be in the dict.
    assert (d["text"], d["kind"], d["reward"]) == ("terrible", "qualifier", -50.0)


def test_decode_time_is_given_on_the_wall_and_cpu_clocks(
    recognizer: Recognizer, corpus: list[CorpusItem]
) -> None:
    """The CPU time is the decoding thread's: positive, and no more than the wall time it took
    (other threads' work, here a busy one, is not counted)."""
    import threading
    import time

    stop = threading.Event()

    def busy() -> None:
        while not stop.is_set():
            sum(range(1000))

    item = next(i for i in corpus if i.phrase == "terrible" and i.voice == "en-us")
    # Once before measuring: the first decode of a recognizer also builds what it loads lazily,
    # which the second would not repeat (the comparison below would then depend on test order).
    recognizer.recognize_file(item.path)
    worker = threading.Thread(target=busy)
    worker.start()
    try:
        r = recognizer.recognize_file(item.path)
    finally:
        stop.set()
        worker.join()
    assert 0 < r.decode_cpu_seconds <= r.decode_seconds + 1e-3
    start = time.thread_time()
    recognizer.recognize_file(item.path)
    assert time.thread_time() - start >= 0.5 * r.decode_cpu_seconds  # the decode itself is counted


def test_white_noise_and_silence_are_rejected(recognizer: Recognizer) -> None:
    rng = np.random.default_rng(1)
    for level in (0.0, 0.01, 0.1, 0.4):
        r = recognizer.recognize(rng.normal(0, level, 16000).astype(np.float32), 16000)
        assert r.text is None and r.kind == "none", (level, r)


def test_out_of_vocabulary_speech_has_lower_confidence(
    recognizer: Recognizer, corpus: list[CorpusItem]
) -> None:
    oov = ["banana", "hello there", "seven", "what time is it", "yellow", "computer", "sandwich"]
    oov_conf = [recognizer.recognize(*_samples(synthesize(t, "en-us"))).confidence for t in oov]
    in_conf = [recognizer.recognize_file(i.path).confidence for i in corpus[::3]]
    assert np.median(oov_conf) < 0.5 < np.median(in_conf)
    assert np.mean(np.array(oov_conf) < 0.5) >= 0.5  # at least half of the foreign words rejected


def test_min_confidence_rejects_and_never_gives_a_meaning(vocabulary, corpus) -> None:  # type: ignore[no-untyped-def]
    strict = Recognizer(vocabulary, RecognizerConfig(min_confidence=1.0))
    r = strict.recognize_file(corpus[0].path)
    assert r.text is None and r.meaning is None and r.kind == "none"


def test_wav_at_44k_stereo_and_8k_are_recognized(
    recognizer: Recognizer, corpus: list[CorpusItem], sox_file
) -> None:  # type: ignore[no-untyped-def]
    item = next(i for i in corpus if i.phrase == "move upwards" and i.voice == "en-us")
    stereo = sox_file(item.path, "stereo44.wav", "-r", "44100", "-c", "2")
    audio = read_wav(stereo)
    assert audio.rate == 44100
    assert recognizer.recognize_file(stereo).best == "move upwards"
    low = sox_file(item.path, "rate8k.wav", "-r", "8000", "-c", "1")
    assert read_wav(low).rate == 8000
    assert recognizer.recognize_file(low).best == "move upwards"
    b24 = sox_file(item.path, "b24.wav", "-b", "24", "-r", "48000")
    assert recognizer.recognize_file(b24).best == "move upwards"


def test_raw_pcm_stream(recognizer: Recognizer, corpus: list[CorpusItem]) -> None:
    item = next(i for i in corpus if i.phrase == "release" and i.voice == "en-us")
    audio = read_wav(item.path)
    pcm = (audio.samples * 32767).astype("<i2").tobytes()
    assert recognizer.recognize_pcm(pcm, audio.rate).best == "release"


def test_bad_files_give_a_clear_error(recognizer: Recognizer, tmp_path: Path) -> None:
    text = tmp_path / "notes.wav"
    text.write_text("not audio")
    with pytest.raises(UserError, match="not a readable PCM WAV"):
        recognizer.recognize_file(text)
    with pytest.raises(UserError, match="not found"):
        recognizer.recognize_file(tmp_path / "missing.wav")
    with pytest.raises(UserError, match="is a directory; give a WAV file"):
        recognizer.recognize_file(tmp_path)
    (tmp_path / "empty.wav").write_bytes(b"")
    with pytest.raises(UserError, match=r"is empty \(0 bytes\)"):
        recognizer.recognize_file(tmp_path / "empty.wav")
    header = tmp_path / "header.wav"
    write_wav(header, np.zeros(1600, np.float32), 16000)
    header.write_bytes(header.read_bytes()[:30])
    with pytest.raises(UserError, match=r"\(it ends inside its header\)"):
        recognizer.recognize_file(header)
    silent = tmp_path / "zero.wav"
    write_wav(silent, np.zeros(0, np.float32), 16000)
    with pytest.raises(UserError, match=r"holds no audio \(0 samples\)"):
        recognizer.recognize_file(silent)


def test_louder_weighs_more(recognizer: Recognizer) -> None:
    loud = recognizer.recognize(*_samples(synthesize("terrible", "en-us", 160, amplitude=200)))
    soft = recognizer.recognize(*_samples(synthesize("terrible", "en-us", 160, amplitude=15)))
    assert loud.loudness > soft.loudness + 10
    assert loud.intensity > 1.0 > soft.intensity
    low, high = recognizer.config.intensity.bounds
    assert low <= soft.intensity and loud.intensity <= high
    # Recognition itself does not depend on the level.
    assert loud.best == soft.best == "terrible"


def test_silence_around_a_word_does_not_make_it_weigh_less(recognizer: Recognizer) -> None:
    """The level was the loudest half of the whole recording, so a push-to-talk "good" held two
    seconds longer was worth half (intensity 0.90 -> 0.50)."""
    x, rate = _samples(synthesize("good", "en-us", 160))
    noise = np.random.default_rng(0).normal(0.0, 1e-3, 2 * rate).astype(np.float32)  # -60 dBFS
    alone = recognizer.recognize(x, rate)
    padded = recognizer.recognize(np.concatenate([noise, x, noise]), rate)
    assert alone.best == padded.best == "good"
    assert padded.loudness == pytest.approx(alone.loudness, abs=1.0)
    assert padded.intensity >= 0.9 * alone.intensity


def test_an_edited_vocabulary_is_recognized_without_code(tmp_path: Path) -> None:
    vocab = parse_vocabulary(
        '[[entry]]\nphrase = "banana"\nkind = "qualifier"\nreward = 5\n'
        '[[entry]]\nphrase = "jump now"\nkind = "command"\ncommand = "move(up)"\n'
    )
    r = Recognizer(vocab)
    assert r.recognize(*_samples(synthesize("banana", "en-us"))).best == "banana"
    assert r.recognize(*_samples(synthesize("jump now", "en-us"))).best == "jump now"


def test_unknown_words_are_named_at_load() -> None:
    vocab = parse_vocabulary('[[entry]]\nphrase = "good zorblax"\nkind = "qualifier"\nreward = 5\n')
    with pytest.raises(UnknownWordError, match="zorblax"):
        Recognizer(vocab)
    fixed = Recognizer(
        vocab, RecognizerConfig(extra_pronunciations={"zorblax": "Z AO R B L AE K S"})
    )
    assert fixed.vocabulary is vocab


def test_write_and_read_round_trip(tmp_path: Path) -> None:
    x = np.sin(np.linspace(0, 100, 8000)).astype(np.float32) * 0.5
    write_wav(tmp_path / "s.wav", x, 8000, channels=2)
    a = read_wav(tmp_path / "s.wav")
    assert a.rate == 8000 and np.allclose(a.samples, x, atol=1e-4)


def _samples(audio) -> tuple[np.ndarray, int]:  # type: ignore[no-untyped-def]
    return audio.samples, audio.rate


def test_rescoring_never_overturns_a_confident_grammar_result(
    vocabulary: Vocabulary, recognizer: Recognizer, corpus: list[CorpusItem]
) -> None:
    # No clip here reaches the default threshold (0.995), so it is lowered to 0 for every
    # result to count as confident: the rescorer must then leave each as the grammar chose it.
    plain = Recognizer(vocabulary, RecognizerConfig(rescore=False, adaptation=None))
    sure = Recognizer(vocabulary, RecognizerConfig(rescore_keep_confidence=0.0, adaptation=None))
    rescored = 0
    for item in corpus[::4]:
        before, kept = plain.recognize_file(item.path), sure.recognize_file(item.path)
        assert kept.best == before.best and sure.last_rescored is None, item.phrase
        after = recognizer.recognize_file(item.path)
        assert after.best in after.nbest and before.best in after.nbest
        rescored += recognizer.last_rescored is not None
    assert rescored > 0  # at the default threshold the rescorer does see these clips


def test_warped_decodes_leave_the_main_decoder_as_it_was(
    vocabulary: Vocabulary, corpus: list[CorpusItem]
) -> None:
    # The second decodes use decoders of their own: the main decoder (whose front end carries
    # state from one utterance to the next) must decode the next utterance as if they had not run.
    def pcm(item: CorpusItem) -> bytes:
        audio = read_wav(item.path)
        return plain.prepare(resample(audio.samples, audio.rate))

    plain, warped = Recognizer(vocabulary), Recognizer(vocabulary)
    first, second = pcm(corpus[3]), pcm(corpus[4])
    plain._decode(first, "phrase")
    warped._decode(first, "phrase")
    extra = warped._warped(first)
    assert len(extra) == len(warped.config.warps)
    assert all(best or scores for best, scores in extra)
    a, b = plain._decode(second, "phrase")[0], warped._decode(second, "phrase")[0]
    assert (a.hypstr, a.score) == (b.hypstr, b.score)


def test_one_decode_when_no_warps(vocabulary: Vocabulary, corpus: list[CorpusItem]) -> None:
    once = Recognizer(vocabulary, RecognizerConfig(warps=()))
    rescored = 0
    for item in corpus[::8]:
        assert once.recognize_file(item.path).best in once.vocabulary.phrases
        if once.last_rescored is not None:  # what the rescorer saw: the main decode alone
            decodes, _ = once.last_rescored
            assert len(decodes) == 1, item.phrase
            rescored += 1
    assert rescored > 0 and not once._warped_decoders  # none was even built
    with pytest.raises(ValueError, match="warps"):
        RecognizerConfig(warps=(0.0,))
