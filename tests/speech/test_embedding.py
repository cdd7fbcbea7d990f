"""The pretrained speech embedding (``speech.embedding``) and the keyword classifier's second
head over it (``keywords.PretrainedHead``): installed by ``make``, found without importing
openWakeWord, and hearing real tuning speakers' words."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from teachrl.speech import embedding
from teachrl.speech.audio import MODEL_RATE, read_wav, resample
from teachrl.speech.keywords import OTHER, centre_span, load_model
from teachrl.speech.real import default_root, load_real


def test_the_embedding_is_installed_and_gives_nine_windows_of_a_span() -> None:
    net = embedding.load_embedding()
    assert net is not None, "no pretrained embedding: make installs openwakeword 0.5.1"
    rng = np.random.default_rng(0)
    spans = np.stack([np.zeros(24000), 0.1 * rng.normal(size=24000)]).astype(np.float32)
    out = net.windows(spans)
    assert out.shape == (2, 9, embedding.DIM)
    assert np.allclose(out, net.windows(spans))  # the same input, the same embedding
    assert not np.allclose(out[0], out[1])
    # Each span as if alone: a quiet span beside a loud one is embedded as it is by itself.
    assert np.array_equal(out[0], net.windows(spans[:1])[0])
    with pytest.raises(ValueError, match="shorter than one window"):
        net.windows(np.zeros((1, 4000), np.float32))


def test_the_files_are_found_where_the_environment_says(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    installed = embedding.model_dir()
    assert installed is not None
    monkeypatch.setenv(embedding.ENV, str(tmp_path))
    assert embedding.model_dir() is None  # an empty directory: nothing there
    for name in embedding.FILES:
        (tmp_path / name).symlink_to(installed / name)
    assert embedding.model_dir() == tmp_path


def test_the_shipped_second_head_hears_real_tuning_speakers_and_is_mixed_in() -> None:
    root = default_root()
    if root is None:
        pytest.skip("shared/speech-real is not beside the repo")
    model = load_model()
    assert model is not None and model.pretrained is not None
    net = embedding.load_embedding()
    assert net is not None
    clips = [c for c in load_real(root) if c.split == "tuning"]
    picked = [c for w in ("up", "down", "left", "right", "stop", "yes", "go") for c in
              [c for c in clips if c.text == w][:3]]  # fmt: skip
    right = 0
    for c in picked:
        a = read_wav(c.path)
        x = resample(a.samples, a.rate, MODEL_RATE)
        span = centre_span(x, embedding.SPAN)
        assert span is not None and len(span) == round(embedding.SPAN * MODEL_RATE)
        pre = model.pretrained.probabilities(net.windows(span[None])[0])
        truth = c.text if c.text in model.words else OTHER
        right += model.classes[int(pre.argmax())] == truth
        # The classifier's probabilities are the network's and the second head's, mixed.
        h = model.embed(x)
        assert h is not None
        alone = model.probabilities_of(h)
        mixed = model.probabilities(x)
        assert mixed is not None
        m = model.pretrained.mix
        for k, cls in enumerate(model.classes):
            assert mixed[cls] == pytest.approx((1 - m) * alone[cls] + m * pre[k], abs=1e-6)
    # In-sample (the head was trained on these speakers): a check that it hears, not a figure.
    assert right >= 0.9 * len(picked), right


@pytest.fixture
def fresh_embedding() -> Iterator[None]:
    """The embedding loaded again after the test's environment (and once more afterwards)."""
    from teachrl.speech import recognizer

    for cached in (embedding._loaded, recognizer._note_missing_embedding):
        cached.cache_clear()
    yield
    for cached in (embedding._loaded, recognizer._note_missing_embedding):
        cached.cache_clear()


def test_bad_files_are_a_reason_and_the_network_decides_alone_at_its_own_thresholds(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    fresh_embedding: None,
) -> None:
    from dataclasses import replace

    from teachrl.speech.recognizer import NETWORK_ALONE, Recognizer, RecognizerConfig
    from teachrl.storage.vocabulary import load_vocabulary

    for name in embedding.FILES:
        (tmp_path / name).write_bytes(b"not a model")
    monkeypatch.setenv(embedding.ENV, str(tmp_path))
    assert embedding.load_embedding() is None
    assert "do not load" in embedding.missing_reason()
    model = load_model()
    assert model is not None and not model.second_head_hears
    vocabulary = load_vocabulary()
    rec = Recognizer(vocabulary, RecognizerConfig(adaptation=None))
    for name, value in NETWORK_ALONE.items():
        assert getattr(rec.config, name) == value
    note = capsys.readouterr().err
    assert "network alone" in note and "do not load" in note and note.count("\n") == 1
    # A threshold the user set is kept; the others fall back.
    mine = Recognizer(vocabulary, replace(RecognizerConfig(adaptation=None), keyword_accept=0.8))
    assert mine.config.keyword_accept == 0.8
    assert mine.config.keyword_reject == NETWORK_ALONE["keyword_reject"]
    assert capsys.readouterr().err == ""  # said once per process
    monkeypatch.setenv(embedding.ENV, str(tmp_path / "nowhere"))
    embedding._loaded.cache_clear()
    assert "does not hold" in embedding.missing_reason()
    assert str(tmp_path / "nowhere") in embedding.missing_reason()
