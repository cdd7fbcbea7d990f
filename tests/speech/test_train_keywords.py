"""The keyword classifier's training inputs (``benchmarks/train_keywords.py``): the vocal tract
length perturbation moves a sound's spectrum by its factor and nothing else."""

from __future__ import annotations

import numpy as np
import pytest
import train_keywords  # benchmarks/, on the path through tests/conftest.py

from teachrl.speech.keywords import log_mel

torch = pytest.importorskip("torch")


def _tones(*hz: float) -> np.ndarray:
    t = np.arange(16000) / 16000
    return np.stack([0.3 * np.sin(2 * np.pi * f * t) for f in hz]).astype(np.float32)


def test_the_torch_features_are_the_recognizers() -> None:
    x = _tones(440.0, 1800.0)
    feats = train_keywords.torch_log_mel(torch.tensor(x)).numpy()
    for row, span in zip(feats, x, strict=True):
        assert np.allclose(row, log_mel(span), atol=1e-3)


def test_a_warp_of_one_changes_nothing_and_others_move_the_spectrum_by_their_factor() -> None:
    x = torch.tensor(_tones(1000.0, 1000.0, 1000.0))
    plain = train_keywords.torch_log_mel(x)
    same = train_keywords.torch_log_mel(x, torch.ones(3))
    assert torch.equal(plain, same)
    warped = train_keywords.torch_log_mel(x, torch.tensor([0.9, 1.0, 1.1]))
    # The band where the tone is loudest, against the bands of tones at the warped frequencies.
    peak = warped.mean(dim=2).argmax(dim=1).tolist()
    expected = train_keywords.torch_log_mel(torch.tensor(_tones(900.0, 1000.0, 1100.0)))
    assert peak == expected.mean(dim=2).argmax(dim=1).tolist()
    assert peak[0] < peak[1] < peak[2]


def test_warp_factors_lie_in_their_range_and_follow_the_seed() -> None:
    g = torch.Generator().manual_seed(3)
    f = train_keywords.warp_factors(1000, g)
    lo, hi = train_keywords.WARP
    assert float(f.min()) >= lo and float(f.max()) <= hi and float(f.std()) > 0.05
    assert torch.equal(f, train_keywords.warp_factors(1000, torch.Generator().manual_seed(3)))


def test_the_second_head_learns_and_hears_in_numpy_what_it_learned_in_torch(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Two classes whose embedding windows differ in a few values, and only in some windows:
    # the convolution and the max pooling must carry it; the numpy head must score as trained.
    monkeypatch.setattr(train_keywords, "PRETRAINED_EPOCHS", 30)
    rng = np.random.default_rng(3)
    n = 200
    labels = rng.integers(0, 2, n)
    x = rng.normal(size=(n, 9, 96)).astype(np.float32)
    where = rng.integers(0, 9, n)
    x[np.arange(n), where, :8] += np.where(labels[:, None] == 1, 3.0, -3.0)
    classes = ("up", "_other_")
    items = [{"label": classes[k], "real": bool(i % 2)} for i, k in enumerate(labels)]
    inputs = {"x": x, "item": np.arange(n)}
    use = np.arange(n) < 150
    head = train_keywords.train_pretrained(inputs, items, use, classes, seed=5)
    assert head.conv[0].shape == (train_keywords.PRETRAINED_HIDDEN, 96, 3)
    assert head.mix == train_keywords.PRETRAINED_MIX
    right = [head.probabilities(x[i]).argmax() == labels[i] for i in range(150, n)]
    assert np.mean(right) >= 0.9, np.mean(right)
    p = head.probabilities(x[0])
    assert p.shape == (2,) and abs(p.sum() - 1) < 1e-9


def test_the_numpy_second_head_scores_exactly_as_the_torch_one() -> None:
    torch.manual_seed(0)
    net = train_keywords.build_pretrained_net(96, 8).eval()
    rng = np.random.default_rng(4)
    mean, std = rng.normal(size=96).astype(np.float32), rng.uniform(0.5, 2, 96).astype(np.float32)
    head = train_keywords.export_pretrained(net, mean, std)
    x = rng.normal(size=(5, 9, 96)).astype(np.float32)
    with torch.no_grad():
        expected = net(torch.tensor((x - mean) / std)).numpy()
    for row, want in zip(x, expected, strict=True):
        assert np.allclose(head.scores(row), want, atol=1e-4)
