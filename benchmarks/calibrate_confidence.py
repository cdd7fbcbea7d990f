"""Fit the recognizer's confidence on the tuning speakers and voices (never the held-out ones).

The confidence is a logistic function of the evidence the recognizer keeps for each decode
(``Recognition.evidence``: the phrase-vs-phone-loop likelihood ratio, the phone loop's match
distance, the rescorer's margin, ...). This fits its weights on the real *tuning* speakers
(``speech.real``) together with the synthesized tuning voices, so that a right phrase scores
high and a wrong phrase or a word outside the vocabulary scores low, and prints the weights and
the figures they give under cross-validation (folds by speaker: a speaker's clips are never in
the fold that is scored on them).

    .venv/bin/python benchmarks/calibrate_confidence.py --cache /tmp/real.json

It reads the decodes ``bench_speech_real.py --split tuning --cache FILE`` left in the cache, and
decodes the synthesized tuning voices (160 wpm, clean) into the same cache.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.speech.corpus import TUNING_VOICES, build_corpus, synthesize
from teachrl.speech.real import default_root, load_real, select
from teachrl.speech.recognizer import CONFIDENCE_FEATURES, Recognizer, RecognizerConfig
from teachrl.storage.vocabulary import load_vocabulary

sys.path.insert(0, str(Path(__file__).parent))
from bench_speech_real import config_key, decode

#: Out-of-vocabulary phrases for the synthesized voices (none of bench_speech's).
SYNTH_OOV = ("yes", "no", "okay", "go", "on", "off", "hello", "wait", "maybe", "three", "coffee")


def feature_matrix(rows: Sequence[Mapping[str, Any]]) -> np.ndarray:
    """The confidence features of each decode (``CONFIDENCE_FEATURES``)."""
    return np.array([[f(r["evidence"]) for f in CONFIDENCE_FEATURES.values()] for r in rows])


def fit_logistic(x: np.ndarray, y: np.ndarray, w: np.ndarray, l2: float) -> np.ndarray:
    """Weighted L2 logistic regression by Newton's method; the last weight is the offset."""
    xb = np.c_[x, np.ones(len(x))]
    beta = np.zeros(xb.shape[1])
    reg = np.full(xb.shape[1], l2)
    reg[-1] = 0.0
    for _ in range(50):
        p = 1 / (1 + np.exp(-np.clip(xb @ beta, -30, 30)))
        grad = xb.T @ (w * (p - y)) + reg * beta
        hess = (xb * (w * p * (1 - p))[:, None]).T @ xb + np.diag(reg + 1e-9)
        step = np.linalg.solve(hess, grad)
        beta -= step
        if np.max(np.abs(step)) < 1e-8:
            break
    return beta


def figures(rows: Sequence[Mapping[str, Any]], conf: np.ndarray, t: float) -> dict[str, float]:
    """Accepted and right / accepted but wrong (in-vocabulary), OOV rejected, at threshold t."""
    inside = np.array([r["inside"] for r in rows])
    right = np.array([r["best"] == r["word"] for r in rows])
    acc = conf >= t
    return {
        "accepted": float(np.mean((acc & right)[inside])),
        "wrong": float(np.mean((acc & ~right)[inside])),
        "oov_rejected": float(np.mean(~acc[~inside])),
    }


def main() -> None:
    """Fit, cross-validate and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, required=True)
    parser.add_argument("--l2", type=float, default=1.0)
    parser.add_argument("--oov-weight", type=float, default=3.0)
    args = parser.parse_args()
    vocab = load_vocabulary()
    cache: dict[str, Any] = json.loads(args.cache.read_text()) if args.cache.is_file() else {}
    # pocketsphinx's own confidence: the keyword classifier off (it would skip or override it).
    recognizer = Recognizer(vocab, RecognizerConfig(adaptation=None, keywords=False))
    root = default_root()
    assert root is not None
    clips = load_real(root)
    real: list[dict[str, Any]] = []
    for inside in (True, False):
        for r in decode(recognizer, select(clips, "tuning", vocab.phrases, inside=inside), cache):
            real.append({**r, "inside": inside, "group": r["speaker"], "real": True})
    synth: list[dict[str, Any]] = []
    key = config_key(recognizer.config)
    with tempfile.TemporaryDirectory() as tmp:
        items = build_corpus(vocab.phrases, TUNING_VOICES, (160,), tmp)
        for item in items:
            k = f"{key}:synth:{item.voice}:{item.speed}:{item.snr_db}:{item.phrase}"
            if k not in cache:
                res = recognizer.recognize_file(item.path)
                cache[k] = {
                    "best": res.best,
                    "evidence": dict(res.evidence),
                    "confidence": res.confidence,
                }
            row = {**cache[k], "word": item.phrase, "inside": True, "group": item.voice}
            synth.append({**row, "real": False})
        for voice in TUNING_VOICES:
            for text in SYNTH_OOV:
                k = f"{key}:synth-oov:{voice}:{text}"
                if k not in cache:
                    a = synthesize(text, voice, 150)
                    res = recognizer.recognize(a.samples, a.rate)
                    cache[k] = {
                        "best": res.best,
                        "evidence": dict(res.evidence),
                        "confidence": res.confidence,
                    }
                synth.append(
                    {**cache[k], "word": text, "inside": False, "group": voice, "real": False}
                )
    args.cache.write_text(json.dumps(cache))
    rows = real + synth
    has = np.array([bool(r["evidence"]) for r in rows])  # none: nothing decoded, or a filler won
    fitted = [r for r in rows if r["evidence"]]
    x = feature_matrix(fitted)
    mean, std = x.mean(axis=0), x.std(axis=0) + 1e-9
    z = (x - mean) / std
    y = np.array([r["inside"] and r["best"] == r["word"] for r in fitted], dtype=float)
    w = np.array([1.0 if r["inside"] else args.oov_weight for r in fitted])
    groups = sorted({r["group"] for r in rows})
    fold = {g: i % 5 for i, g in enumerate(groups)}
    folds = np.array([fold[r["group"]] for r in fitted])
    cv = np.zeros(len(fitted))
    for f in range(5):
        beta = fit_logistic(z[folds != f], y[folds != f], w[folds != f], args.l2)
        held = folds == f
        cv[held] = 1 / (1 + np.exp(-(np.c_[z[held], np.ones(held.sum())] @ beta)))
    conf = np.zeros(len(rows))
    conf[has] = cv
    shipped = np.array([r["confidence"] for r in rows])
    is_real = np.array([r["real"] for r in rows])
    for name, c, thresholds in (
        ("shipped confidence", shipped, (0.5,)),
        ("refitted (folds by speaker/voice)", conf, (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)),
    ):
        for t in thresholds:
            fr = figures([r for r in rows if r["real"]], c[is_real], t)
            fs = figures([r for r in rows if not r["real"]], c[~is_real], t)
            print(
                f"{name} at {t:.1f}: real: right {fr['accepted']:.1%} wrong {fr['wrong']:.1%} "
                f"oov rejected {fr['oov_rejected']:.1%} | synthesized: right {fs['accepted']:.1%} "
                f"wrong {fs['wrong']:.1%} oov rejected {fs['oov_rejected']:.1%}"
            )
    beta = fit_logistic(z, y, w, args.l2)
    weights = beta[:-1] / std
    offset = beta[-1] - float(np.sum(beta[:-1] * mean / std))
    print("weights (raw features):")
    for name, v in zip(CONFIDENCE_FEATURES, weights, strict=True):
        print(f"    {name!r}: {v:.4f},")
    print(f"offset: {offset:.4f}")
    print(f"(real rows {int(is_real.sum())}, synthesized rows {int((~is_real).sum())})")


if __name__ == "__main__":
    main()
