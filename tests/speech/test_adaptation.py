"""Speaker adaptation: the model files are read right, pocketsphinx applies the transform we
write, the transform fits the speaker, and a recognizer adapts during a session."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from checks import assert_one_line_error

from teachrl.core.vocabulary import Vocabulary
from teachrl.speech.adaptation import (
    AcousticModel,
    AdaptationConfig,
    SpeakerAdapter,
    SpeakerStatistics,
    features,
    write_means,
    write_mllr,
)
from teachrl.speech.audio import read_wav, resample
from teachrl.speech.corpus import CorpusItem, build_corpus
from teachrl.speech.grammar import jsgf_grammar
from teachrl.speech.recognizer import Recognizer, RecognizerConfig

ps = pytest.importorskip("pocketsphinx")

#: A tuning voice that the model hears less well than the US voices.
VOICE = "en-gb-x-gbclan"


@pytest.fixture(scope="module")
def model() -> AcousticModel:
    return AcousticModel.load(ps.get_model_path("en-us/en-us"))


@pytest.fixture(scope="module")
def speaker(vocabulary: Vocabulary, corpus_dir: Path) -> list[CorpusItem]:
    """One speaker at three speeds, clean."""
    return build_corpus(vocabulary.phrases, (VOICE,), (130, 160, 190), corpus_dir / "speaker")


def _pcm(recognizer: Recognizer, item: CorpusItem) -> bytes:
    audio = read_wav(item.path)
    return recognizer.prepare(resample(audio.samples, audio.rate))


def test_the_model_files_are_read_whole(model: AcousticModel) -> None:
    n_cb, n_streams, n_density, dim = model.means.shape
    assert (n_streams, dim) == (3, 13) and n_cb == len(model.ciphones)
    assert "SIL" in model.ciphones and model.ciphones[0].startswith("+")
    assert model.variances.shape == model.means.shape and np.all(model.variances > 0)
    # Each senone's mixture weights are a distribution (8-bit quantized, so roughly).
    sums = np.exp(model.log_weights).sum(axis=1)
    assert model.log_weights.shape[:2] == (3, n_density)
    assert np.all(np.abs(sums - 1.0) < 0.1), (sums.min(), sums.max())


def test_delta_windows_are_sphinx_s() -> None:
    ramp = np.arange(20, dtype=float)[:, None] * np.ones(13)
    static, delta, accel = features(ramp)
    assert np.allclose(static.mean(axis=0), 0.0)  # batch CMN
    assert np.allclose(delta[3:-3], 4.0)  # c[t+2] - c[t-2]
    assert np.allclose(accel[3:-3], 0.0)
    assert np.allclose(delta[0], ramp[2] - ramp[0])  # edges repeat the first frame


def test_no_speech_gives_the_identity(model: AcousticModel) -> None:
    for a, b in SpeakerStatistics(model).transform(prior=20.0):
        assert np.allclose(a, np.eye(13)) and np.allclose(b, 0.0)


def test_pocketsphinx_decodes_with_the_means_we_write(
    tmp_path: Path, recognizer: Recognizer, corpus: list[CorpusItem], model: AcousticModel
) -> None:
    pcm = _pcm(recognizer, corpus[0])
    identity = [(np.eye(13), np.zeros(13))] * 3
    shifted = [(np.eye(13) * 0.98, np.full(13, 0.5)), *identity[1:]]

    def score(**options: str) -> float:
        d = ps.Decoder(samprate=16000, lm=None, loglevel="FATAL", **options)
        d.add_jsgf_string("phrase", jsgf_grammar(recognizer.vocabulary))
        d.activate_search("phrase")
        d.start_utt()
        d.process_raw(pcm, full_utt=True)
        d.end_utt()
        return float(d.hyp().score)

    shipped = score()
    assert score(mean=str(write_means(model.means, tmp_path / "m0"))) == shipped
    assert score(mllr=str(write_mllr(identity, tmp_path / "t0"))) == shipped
    # Our transform of the means is pocketsphinx's own MLLR, to float32 rounding.
    moved = score(mean=str(write_means(model.transformed(shifted).means, tmp_path / "m1")))
    assert moved != shipped
    assert moved == pytest.approx(score(mllr=str(write_mllr(shifted, tmp_path / "t1"))), rel=1e-3)


def test_the_transform_fits_the_speaker_on_speech_it_did_not_see(
    recognizer: Recognizer, model: AcousticModel, speaker: list[CorpusItem]
) -> None:
    adapter = SpeakerAdapter(ps, recognizer._dictionary(), AdaptationConfig())
    seen = [i for i in speaker if i.speed != 190]
    unseen = [i for i in speaker if i.speed == 190]
    for item in seen:
        aligned = adapter._aligner.align(_pcm(recognizer, item), item.phrase)
        assert aligned is not None, item.phrase
        adapter.statistics.add(*aligned)
    transformed = model.transformed(adapter.statistics.transform(prior=20.0))
    mapped = replace(transformed, means=adapter.statistics.map_means(transformed.means, 5.0))
    assert np.array_equal(mapped.means, adapter.means())
    gains: dict[str, list[float]] = {"mllr": [], "map": []}
    for item in unseen:
        aligned = adapter._aligner.align(_pcm(recognizer, item), item.phrase)
        assert aligned is not None
        base = model.score(*aligned)
        gains["mllr"].append(transformed.score(*aligned) - base)
        gains["map"].append(mapped.score(*aligned) - base)
    # Each adapted model explains nearly every new utterance of the speaker better, MAP most.
    for g in gains.values():
        assert np.mean(np.array(g) > 0) >= 0.9, g
    assert np.mean(gains["map"]) > np.mean(gains["mllr"]) > 1.0


def test_a_session_adapts_then_settles_and_forgets_on_reset(
    vocabulary: Vocabulary, speaker: list[CorpusItem]
) -> None:
    # pocketsphinx's adaptation: the keyword classifier off (it hears the isolated words right
    # unadapted, leaving adaptation nothing to gain on them).
    config = RecognizerConfig(
        adaptation=AdaptationConfig(first_after=10, last_after=40), keywords=False
    )
    session = Recognizer(vocabulary, config)
    plain = Recognizer(vocabulary, RecognizerConfig(adaptation=None, keywords=False))
    seen = [i for i in speaker if i.speed != 190]
    unseen = [i for i in speaker if i.speed == 190]
    counts = []
    for item in seen:
        session.recognize_file(item.path)
        counts.append(session.adapted)
    assert counts[8] == 0 and max(counts) == 3  # transforms after 10, 20 and 40 accepted
    before = np.mean([plain.recognize_file(i.path).best == i.phrase for i in unseen])
    after = np.mean([session.recognize_file(i.path).best == i.phrase for i in unseen])
    assert session.adapted == 3  # settled: nothing more is fitted
    assert after > before, (before, after)
    session.reset_speaker()
    assert session.adapted == 0 and "mean" not in session._settings


def test_a_returning_speaker_is_heard_adapted_from_the_first_word(
    tmp_path: Path, vocabulary: Vocabulary, speaker: list[CorpusItem]
) -> None:
    profile = tmp_path / "alice.npz"
    seen = [i for i in speaker if i.speed != 190]
    unseen = [i for i in speaker if i.speed == 190]
    first = Recognizer(vocabulary, RecognizerConfig(adaptation=AdaptationConfig(profile=profile)))
    for item in seen:
        first.recognize_file(item.path)
    assert first.adapted == 3 and profile.exists()
    # A new process: the profile is read at start, the model is adapted before a word is heard.
    again = Recognizer(vocabulary, RecognizerConfig(adaptation=AdaptationConfig(profile=profile)))
    assert again.adapted == 3
    assert np.array_equal(again._adapter.means(), first._adapter.means())  # type: ignore[union-attr]
    heard = [again.recognize_file(i.path).best for i in unseen]
    assert heard == [first.recognize_file(i.path).best for i in unseen]


def test_a_bad_profile_is_a_one_line_error(tmp_path: Path, corpus: list[CorpusItem]) -> None:
    from typer.testing import CliRunner

    from teachrl.cli import app

    bad = tmp_path / "bob.npz"
    bad.write_bytes(b"not a profile")
    result = CliRunner().invoke(app, ["hear", str(corpus[0].path), "--speaker", str(bad)])
    assert_one_line_error(result.exit_code, result.output, "not a teachrl speaker profile")
    result = CliRunner().invoke(app, ["teach", "--speaker", str(bad)])
    assert_one_line_error(result.exit_code, result.output, "--voice")


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="growth"):
        AdaptationConfig(growth=1.0)
    with pytest.raises(ValueError, match="map_weight"):
        AdaptationConfig(map_weight=0.0)
    with pytest.raises(ValueError, match="last_after"):
        AdaptationConfig(first_after=10, last_after=5)
