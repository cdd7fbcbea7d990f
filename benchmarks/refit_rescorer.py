"""Refit the n-best rescorer's weights on the real tuning speakers and the synthesized tuning
voices together (never a held-out speaker or voice).

Decodes each in-vocabulary utterance once with the given recognizer, keeps what its rescorer saw
(``Recognizer.last_rescored``: each decode's best path and n-best scores, and the phone-loop
distances), and fits the six weights (``RecognizerConfig.rescore_weights``) as a conditional
logit over each utterance's candidate phrases, the real and the synthesized utterances weighted
alike in total, L2 toward 0. Prints the best-phrase accuracy of the shipped and the refitted
weights, folds by speaker or voice (a speaker's clips are never scored by weights fitted on
them), then the weights fitted on everything.

    .venv/bin/python benchmarks/refit_rescorer.py --cache /tmp/rescorer.json
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.speech.corpus import TUNING_VOICES, build_corpus
from teachrl.speech.real import default_root, load_real, select
from teachrl.speech.recognizer import RESCORE_GRAMMAR_FLOOR, Recognizer, RecognizerConfig
from teachrl.storage.vocabulary import load_vocabulary


def candidate_features(
    decodes: Sequence[Any], distances: dict[str, float]
) -> dict[str, list[float]]:
    """Each candidate phrase's six rescorer features, summed over the decodes (the terms of
    ``Recognizer._rescored``)."""
    candidates = list(dict.fromkeys(p for _, scores in decodes for p in scores))
    out = {p: [0.0] * 6 for p in candidates}
    for best, scores in decodes:
        complete = best in scores
        first = next(iter(scores), None)
        top = max((math.log(max(v, 1e-300)) for v in scores.values()), default=0.0)
        for p in candidates:
            grammar = (
                max(10.0 * (math.log(max(scores[p], 1e-300)) - top), RESCORE_GRAMMAR_FLOOR)
                if p in scores
                else RESCORE_GRAMMAR_FLOOR
            )
            f = out[p]
            f[0] += float(complete and p == best)
            f[1] += float(p == first)
            f[2] += grammar
            f[3] += float(p not in scores)
            f[4] += distances[p] if complete else 0.0
            f[5] += 0.0 if complete else distances[p]
    return out


def fit(items: list[dict[str, Any]], l2: float) -> np.ndarray:
    """The conditional-logit weights over the items' candidates (Newton's method)."""
    w = np.zeros(6)
    for _ in range(100):
        grad = l2 * w
        hess = l2 * np.eye(6)
        for it in items:
            x = np.array(list(it["features"].values()))
            z = x @ w
            p = np.exp(z - z.max())
            p /= p.sum()
            truth = list(it["features"]).index(it["word"])
            mean = p @ x
            grad -= it["weight"] * (x[truth] - mean)
            hess += it["weight"] * ((x * p[:, None]).T @ x - np.outer(mean, mean))
        step = np.linalg.solve(hess, grad)
        w -= step
        if np.max(np.abs(step)) < 1e-7:
            break
    return w


def right(it: dict[str, Any], w: np.ndarray) -> bool:
    """Whether the weights pick the true phrase (the grammar's choice when not rescored)."""
    if it["features"] is None:
        return bool(it["best"] == it["word"])
    names = list(it["features"])
    scores = np.array(list(it["features"].values())) @ w
    return names[int(np.argmax(scores))] == it["word"]


def main() -> None:
    """Decode (or read the cache), fit, print."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cache", type=Path, required=True)
    parser.add_argument("--l2", type=float, default=10.0)
    parser.add_argument(
        "--drop-variant", action="append", default=[], help="an accent variant to leave out, AE:AH"
    )
    parser.add_argument("--clean", action="store_true", help="synthesized: clean audio only")
    args = parser.parse_args()
    vocab = load_vocabulary()
    # pocketsphinx's own stages: the keyword classifier off (it would skip them).
    config = RecognizerConfig(adaptation=None, keywords=False)
    drop = {tuple(v.split(":")) for v in args.drop_variant}
    config = replace(
        config, phone_variants=tuple(v for v in config.phone_variants if v not in drop)
    )
    key = repr(config)
    cache: dict[str, Any] = json.loads(args.cache.read_text()) if args.cache.is_file() else {}
    items: list[dict[str, Any]] = cache.get(key, [])
    if not items:
        recognizer = Recognizer(vocab, config)
        root = default_root()
        assert root is not None
        sources: list[tuple[str, Path, str, bool]] = [
            (c.text, c.path, c.speaker, True)
            for c in select(load_real(root), "tuning", vocab.phrases, inside=True)
        ]
        with tempfile.TemporaryDirectory() as tmp:
            snrs = (None,) if args.clean else (None, 20.0)
            for item in build_corpus(vocab.phrases, TUNING_VOICES, (160,), tmp, snrs):
                sources.append((item.phrase, item.path, item.voice, False))
            for word, path, group, real in sources:
                res = recognizer.recognize_file(path)
                seen = recognizer.last_rescored
                feats = candidate_features(*seen) if seen is not None else None
                items.append(
                    {
                        "word": word,
                        "best": res.best,
                        "group": group,
                        "real": real,
                        "features": feats,
                    }
                )
        cache[key] = items
        args.cache.write_text(json.dumps(cache))
    n_real = sum(it["real"] for it in items)
    for it in items:
        it["weight"] = 0.5 / n_real if it["real"] else 0.5 / (len(items) - n_real)
    fittable = [it for it in items if it["features"] and it["word"] in it["features"]]
    shipped = np.array(config.rescore_weights)
    groups = sorted({it["group"] for it in items})
    fold = {g: i % 5 for i, g in enumerate(groups)}
    cv_right = {}
    for f in range(5):
        w = fit([it for it in fittable if fold[it["group"]] != f], args.l2 * 1e-3)
        for i, it in enumerate(items):
            if fold[it["group"]] == f:
                cv_right[i] = right(it, w)
    for name, real in (("real tuning speakers", True), ("synthesized tuning voices", False)):
        idx = [i for i, it in enumerate(items) if it["real"] == real]
        print(
            f"{name} ({len(idx)}): shipped weights "
            f"{np.mean([right(items[i], shipped) for i in idx]):.1%}, refitted (folds by "
            f"speaker/voice) {np.mean([cv_right[i] for i in idx]):.1%}; rescored "
            f"{np.mean([items[i]['features'] is not None for i in idx]):.0%}"
        )
    w = fit(fittable, args.l2 * 1e-3)
    print("rescore_weights =", tuple(round(float(v), 3) for v in w))


if __name__ == "__main__":
    main()
