"""Choose the keyword classifier's thresholds (``RecognizerConfig.keyword_accept`` and
``keyword_reject``) on the real tuning speakers and the synthesized tuning voices.

Each tuning utterance is decoded once by pocketsphinx alone (the recognizer with ``keywords``
off) and heard by the keyword model of the training fold that did *not* see its speaker or voice
(``train_keywords.py --folds 3 --fold-dir DIR``), so the classifier's probabilities are what it
gives a new speaker. Then every pair of thresholds is simulated and its figures printed: real
in-vocabulary words accepted and right / accepted but wrong, real out-of-vocabulary words
rejected; the same on the synthesized tuning voices (160 wpm, clean: every phrase, and words
outside the vocabulary).

    .venv/bin/python benchmarks/calibrate_keywords.py --folds /tmp/kw_folds --cache /tmp/kwcal.json

With only some folds' models in ``--folds``, only the utterances those folds left out are used.
``--enrolled-acceptance`` chooses ``RecognizerConfig.keyword_enrolled_*`` on the tuning speakers'
enrolment (``enrolled_rows``: each speaker enrolled as ``bench_speech_real.py --enrolment``
enrols the held-out ones, heard by its fold's model, with its own and other speakers' stray
words):

    .venv/bin/python benchmarks/calibrate_keywords.py --folds /tmp/kw_folds \
        --cache /tmp/kwcal.json --enrolled-acceptance [--min-clips 4]

(``--min-clips``: enrol the speakers with that many in-vocabulary clips, 6 by default; also
for ``--enrolment``.)

``--phrase-confidence 0 0.6 0.7`` prints what a stricter bar for the phrases the classifier
does not know (``RecognizerConfig.keyword_phrase_confidence``) does to the same figures.
``--drop-variant AE:AH`` (repeatable) decodes without that accent variant
(``RecognizerConfig.phone_variants``); give it a cache of its own.
"""

from __future__ import annotations

import argparse
import itertools
import json
import tempfile
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.speech.audio import MODEL_RATE, read_wav, resample
from teachrl.speech.corpus import TUNING_VOICES, build_corpus
from teachrl.speech.keywords import (
    ENROLMENT_WEIGHT,
    OTHER,
    KeywordModel,
    KeywordSpeaker,
    fold_of,
    load_model,
)
from teachrl.speech.real import RealClip, default_root, load_real, stray_sample
from teachrl.speech.recognizer import Recognizer, RecognizerConfig
from teachrl.storage.vocabulary import load_vocabulary

#: Words outside the vocabulary said by the synthesized tuning voices (calibrate_confidence's).
SYNTH_OOV = ("yes", "no", "okay", "go", "on", "off", "hello", "wait", "maybe", "three", "coffee")


#: The thresholds simulated: (accept, reject, agree, disagree); 2 is off.
GRID = tuple(
    itertools.product(
        (0.4, 0.45, 0.5, 0.55, 0.6, 0.7, 0.8, 0.9),
        (0.5, 0.6, 0.7, 0.8, 0.9, 2.0),
        (0.2, 0.3, 0.4, 2.0),
        (0.3, 0.4, 0.5, 2.0),
    )
)


#: pocketsphinx alone: thresholds no probability reaches.
ALONE = (2.0, 2.0, 2.0, 2.0)


def shipped() -> tuple[float, float, float, float]:
    """The thresholds ``RecognizerConfig`` ships: (accept, reject, agree, disagree)."""
    c = RecognizerConfig()
    return (c.keyword_accept, c.keyword_reject, c.keyword_agree, c.keyword_disagree)


def meets_rule(f: list[float], alone: list[float]) -> bool:
    """The thresholds' rule, for :func:`figures` ``f``: at most 3% of the real words accepted
    wrong, at least 90% of the real stray words rejected, and the synthesized words accepted
    and right no fewer than with pocketsphinx alone (``alone``)."""
    return f[1] <= 0.03 and f[2] >= 0.9 and f[3] >= alone[3]


def rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Every tuning utterance: truth, pocketsphinx's result, the out-of-fold probabilities."""
    vocab = load_vocabulary()
    cache: dict[str, Any] = json.loads(args.cache.read_text()) if args.cache.is_file() else {}
    drop = {tuple(v.split(":")) for v in args.drop_variant}
    variants = tuple(v for v in RecognizerConfig().phone_variants if v not in drop)
    config = RecognizerConfig(adaptation=None, keywords=False, phone_variants=variants)
    recognizer = Recognizer(vocab, config)
    # Fold k's model left out the speakers and voices of fold k (of ``--of``); an utterance
    # whose fold's model is missing is not used.
    models = [load_model(args.folds / f"fold{k}.npz") for k in range(args.of)]
    if any(m is not None and m.pretrained is not None and not m.second_head_hears for m in models):
        from teachrl.speech.embedding import missing_reason

        raise SystemExit(
            f"error: the fold models have a second head, but its embedding cannot run: "
            f"{missing_reason()}"
        )
    root = args.root or default_root()
    items: list[tuple[str, Path, str | None, str, bool]] = []  # key, path, truth, group, real
    for clip in load_real(root):
        if clip.split == "tuning":
            truth = clip.text if clip.text in vocab.phrases else None
            items.append((str(clip.path), clip.path, truth, clip.speaker, True))
    tmp = Path(tempfile.mkdtemp(prefix="kwcal"))
    for it in build_corpus(vocab.phrases, TUNING_VOICES, (160,), tmp):
        items.append((f"synth:{it.voice}:{it.phrase}", it.path, it.phrase, it.voice, False))
    for it in build_corpus(SYNTH_OOV, TUNING_VOICES, (160,), tmp):
        items.append((f"synth-oov:{it.voice}:{it.phrase}", it.path, None, it.voice, False))
    out = []
    for key, path, truth, group, real in items:
        model = models[fold_of(group, args.of)]
        if model is None and not args.decode_only:
            continue
        if key not in cache:
            r = recognizer.recognize_file(path)
            cache[key] = {"best": r.best, "text": r.text, "confidence": r.confidence}
        if model is None:
            continue
        audio = read_wav(path)
        x = resample(audio.samples, audio.rate, MODEL_RATE)
        h = model.embed(x)
        pre = None if h is None else model.pretrained_probabilities(x)
        probs = None if h is None else model.probabilities_of(h, None, pre)
        out.append(
            {**cache[key], "truth": truth, "real": real, "probs": probs, "h": h, "pre": pre,
             "key": key, "group": group, "model": model}
        )  # fmt: skip
    args.cache.write_text(json.dumps(cache))
    return out


def examples_of(
    model: KeywordModel, rows: Iterable[dict[str, Any]], weight: float
) -> KeywordSpeaker:
    """The classifier's examples of a speaker enrolled on ``rows`` (their embeddings)."""
    speaker = KeywordSpeaker(model.words, weight)
    for r in rows:
        if r["h"] is not None:
            speaker.add(r["truth"], r["h"])
    return speaker


def heard(
    row: dict[str, Any], speaker: KeywordSpeaker, t: tuple[float, ...], words: set[str]
) -> str | None:
    """What the recognizer accepts for a row once the classifier knows the speaker."""
    model = row["model"]
    probs = None if row["h"] is None else model.probabilities_of(row["h"], speaker, row["pre"])
    return decide({**row, "probs": probs}, t, words)


def enrolment(
    rows: list[dict[str, Any]],
    t: tuple[float, ...],
    words: set[str],
    weight: float,
    min_clips: int = 6,
) -> tuple[list[float], int]:
    """What enrolling the classifier buys the real tuning speakers with ``min_clips``+
    in-vocabulary clips (as ``bench_speech_real.py --enrolment`` does for the held-out ones:
    enrolled on every other clip in file order, heard on the rest, and back; also their
    out-of-vocabulary clips heard after enrolment): accepted and right, accepted but wrong,
    out-of-vocabulary rejected, and how many speakers. pocketsphinx's decodes are those without
    enrolment."""
    by_speaker: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        if r["real"]:
            by_speaker.setdefault(r["group"], []).append(r)
    said, stray, speakers = [], [], 0
    for group in by_speaker.values():
        inside = sorted((r for r in group if r["truth"] is not None), key=lambda r: r["key"])
        if len(inside) < min_clips:
            continue
        speakers += 1
        outside = [r for r in group if r["truth"] is None]
        for half in (0, 1):
            speaker = examples_of(inside[0]["model"], inside[half::2], weight)

            said += [(heard(r, speaker, t, words), r["truth"]) for r in inside[1 - half :: 2]]
            stray += [heard(r, speaker, t, words) is None for r in outside]
    right = float(np.mean([s == t for s, t in said]))
    wrong = float(np.mean([s not in (None, t) for s, t in said]))
    return [right, wrong, float(np.mean(stray))], speakers


def enrolled_rows(
    data: list[dict[str, Any]], cache: dict[str, Any], cache_path: Path, min_clips: int = 6
) -> list[dict[str, Any]]:
    """The real tuning speakers with ``min_clips``+ in-vocabulary clips, enrolled as
    ``bench_speech_real.py --enrolment`` enrols them (every other clip in file order, heard on
    the rest, and back), each heard by the fold model that left it out: per heard clip, its
    kind (``said``: one of the speaker's own words; ``own``: the speaker's own stray clip;
    ``other``: another speaker's stray clip, of the same fold, so that the fold model never saw
    it), pocketsphinx's result after enrolment (decoded with the classifier off and no
    unsupervised adaptation, cached: ``best``, ``text``, ``conf``), the classifier's
    probabilities with the speaker's examples, and the utterance's similarity to the
    speaker's own clips of each word it enrolled (``KeywordSpeaker.similarity``)."""
    from teachrl.speech.adaptation import AdaptationConfig

    vocab = load_vocabulary()
    # Never adapting unsupervised: what was enrolled is what is heard with (the bench's test
    # halves are too short to reach the next refit anyway).
    config = RecognizerConfig(keywords=False, adaptation=AdaptationConfig(min_confidence=2.0))
    recognizer: Recognizer | None = None
    by_speaker: dict[str, list[dict[str, Any]]] = {}
    for r in data:
        if r["real"]:
            by_speaker.setdefault(r["group"], []).append(r)
    out = []
    for speaker, group in sorted(by_speaker.items()):
        inside = sorted((r for r in group if r["truth"] is not None), key=lambda r: r["key"])
        if len(inside) < min_clips:
            continue
        model = inside[0]["model"]
        own = [r for r in group if r["truth"] is None]
        pool = {
            r["key"]: r for r in data if r["real"] and r["truth"] is None and r["model"] is model
        }
        clips = [RealClip(Path(k), "", r["group"], "") for k, r in pool.items()]
        for half in (0, 1):
            enrol, test = inside[half::2], inside[1 - half :: 2]
            heard = (
                [("said", r) for r in test]
                + [("own", r) for r in own]
                + [("other", pool[str(c.path)]) for c in stray_sample(speaker, half, clips)]
            )
            keys = [f"enrolled:{speaker}:{half}:{r['key']}" for _, r in heard]
            if any(k not in cache for k in keys):
                if recognizer is None:
                    recognizer = Recognizer(vocab, config)
                recognizer.reset_speaker()
                for r in enrol:
                    audio = read_wav(r["key"])
                    recognizer.enroll(audio.samples, audio.rate, r["truth"])
                recognizer.finish_enrolment()
                for k, (_, r) in zip(keys, heard, strict=True):
                    if k not in cache:
                        res = recognizer.recognize_file(r["key"])
                        cache[k] = {"best": res.best, "text": res.text, "conf": res.confidence}
                cache_path.write_text(json.dumps(cache))
            examples = examples_of(model, enrol, ENROLMENT_WEIGHT)
            for k, (kind, r) in zip(keys, heard, strict=True):
                h = r["h"]
                # The cache keeps pocketsphinx's confidence as "conf" (older caches too); a
                # row carries it as "confidence", as rows() does.
                c = cache[k]
                out.append(
                    {"best": c["best"], "text": c["text"], "confidence": c["conf"],
                     "kind": kind, "truth": r["truth"], "speaker": speaker,
                     "probs": None if h is None else model.probabilities_of(h, examples, r["pre"]),
                     "similar": {} if h is None else {
                         w: s for w in model.words if (s := examples.similarity(w, h)) is not None
                     }}
                )  # fmt: skip
    return out


def decide(row: dict[str, Any], t: tuple[float, ...], words: set[str]) -> str | None:
    """What the recognizer with the classifier accepts for one utterance (None: rejected), at
    thresholds ``t`` = (accept, reject, agree, disagree) or (..., phrase confidence:
    ``RecognizerConfig.keyword_phrase_confidence``)."""
    accept, reject, agree, disagree, *more = t
    probs = row["probs"]
    if probs is not None:
        word = max(words, key=lambda w: probs[w])
        if probs[word] >= accept:
            return word
        if row["best"] in words and probs[OTHER] >= reject:
            return None
        if row["best"] == word and probs[word] >= agree:
            return word
        if row["best"] != word and probs[word] >= disagree:
            return None
        if more and row["text"] not in words and row["confidence"] < more[0]:
            return None
    return row["text"]  # type: ignore[no-any-return]


def decide_enrolled(
    row: dict[str, Any], t: tuple[float, ...], words: set[str], e: tuple[float, ...] | None
) -> str | None:
    """:func:`decide` for an enrolled speaker's utterance, with the enrolled acceptance of
    ``RecognizerConfig.keyword_enrolled_*`` at ``e`` = (similar, accept, dissimilar); None:
    without it."""
    probs = row["probs"]
    if e is not None and probs is not None:
        similar, accept, dissimilar = e
        word = max(words, key=lambda w: probs[w])
        if (s := row["similar"].get(word)) is not None:
            if s < dissimilar:
                # Unlike the speaker's own clips of it: the word cannot be the result (neither
                # decided by the classifier alone nor pocketsphinx's choice).
                return None if row["best"] == word else decide(row, (2.0, *t[1:]), words)
            if s >= similar and probs[word] >= accept:
                return word
    return decide(row, t, words)


def enrolled_figures(
    rows: list[dict[str, Any]], t: tuple[float, ...], words: set[str], e: tuple[float, ...] | None
) -> list[float]:
    """Enrolled speakers: their words accepted and right, accepted but wrong; their own stray
    clips rejected, other speakers' stray clips rejected."""
    said = [(decide_enrolled(r, t, words, e), r["truth"]) for r in rows if r["kind"] == "said"]
    return [
        float(np.mean([s == t for s, t in said])),
        float(np.mean([s not in (None, t) for s, t in said])),
        *(
            float(
                np.mean([decide_enrolled(r, t, words, e) is None for r in rows if r["kind"] == k])
            )
            for k in ("own", "other")
        ),
    ]


def other_phrases(
    rows: list[dict[str, Any]], t: tuple[float, ...], words: set[str], e: tuple[float, ...] | None
) -> float:
    """The synthesized tuning voices, each enrolled (the classifier only) on its clips of the
    classifier's words: its other phrases (qualifiers, multi-word commands, controls) accepted
    and right, with enrolled acceptance at ``e`` (pocketsphinx's decodes unenrolled). What the
    real set cannot tell: that enrolment leaves the phrases no one recorded alone."""
    voices: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        if not r["real"] and r["truth"] is not None:
            voices.setdefault(r["group"], []).append(r)
    right = []
    for group in voices.values():
        model = group[0]["model"]
        examples = examples_of(model, (r for r in group if r["truth"] in words), ENROLMENT_WEIGHT)
        for r in group:
            if r["truth"] in words:
                continue
            h = r["h"]
            row = {**r, "similar": {}}
            if h is not None:
                row["probs"] = model.probabilities_of(h, examples, r["pre"])
                sims = {w: examples.similarity(w, h) for w in model.words}
                row["similar"] = {w: v for w, v in sims.items() if v is not None}
            right.append(decide_enrolled(row, t, words, e) == r["truth"])
    return float(np.mean(right))


def mixes(
    rows: list[dict[str, Any]], weights: list[float], words: set[str], alone: list[float], top: int
) -> None:
    """The rule's best thresholds with the second head (``keywords.PretrainedHead``) weighed
    at each of ``weights``, every fold model's own weight put back afterwards."""
    for mix in weights:
        print(f"second head's weight {mix:g}:")
        remixed = []
        for r in rows:
            model = r["model"]
            if r["h"] is not None and model.pretrained is not None:
                model = replace(model, pretrained=replace(model.pretrained, mix=mix))
                r = {**r, "probs": model.probabilities_of(r["h"], None, r["pre"])}
            remixed.append(r)
        ok = [(t, f) for t in GRID if meets_rule(f := figures(remixed, t, words), alone)]
        for t, f in sorted(ok, key=lambda tf: -tf[1][0])[:top]:
            print(" ", " ".join(f"{v:.2f}" for v in t), "|", " ".join(f"{v:.1%}" for v in f))


def figures(rows: list[dict[str, Any]], t: tuple[float, ...], words: set[str]) -> list[float]:
    """Real right, wrong, OOV rejected; synthesized right, wrong, OOV rejected."""
    out = []
    for real in (True, False):
        inside = [r for r in rows if r["real"] == real and r["truth"] is not None]
        outside = [r for r in rows if r["real"] == real and r["truth"] is None]
        said = [(decide(r, t, words), r["truth"]) for r in inside]
        out += [
            float(np.mean([s == t for s, t in said])),
            float(np.mean([s not in (None, t) for s, t in said])),
            float(np.mean([decide(r, t, words) is None for r in outside])),
        ]
    return out


def other_phrases_right(rows: list[dict[str, Any]], t: tuple[float, ...], words: set[str]) -> float:
    """The synthesized tuning voices' phrases that are not the classifier's words (qualifiers,
    controls, multi-word commands) accepted and right: what a stricter bar for them costs."""
    said = [r for r in rows if not r["real"] and r["truth"] not in (None, *words)]
    return float(np.mean([decide(r, t, words) == r["truth"] for r in said]))


def phrase_confidence(rows: list[dict[str, Any]], bars: list[float], words: set[str]) -> None:
    """Print what ``RecognizerConfig.keyword_phrase_confidence`` at each of ``bars`` does at
    the shipped thresholds, and the thresholds' rule with it, guarded: the synthesized voices'
    other phrases (the qualifiers, which no real clip says) accepted and right no more than 1
    point under pocketsphinx alone."""
    alone = figures(rows, ALONE, words)
    floor = other_phrases_right(rows, ALONE, words) - 0.01
    print(
        "phrase confidence | real: right wrong OOV-rejected | synthesized: right wrong "
        f"OOV-rejected | synthesized other phrases right (the guard: >= {floor:.1%})"
    )
    for bar in bars:
        t = (*shipped(), bar)
        row = " ".join(f"{v:.1%}" for v in figures(rows, t, words))
        other = other_phrases_right(rows, t, words)
        print(f"{bar:.2f} at the shipped thresholds | {row} | {other:.1%}")
    for bar in bars:
        fine = []
        for t4 in GRID:
            f = figures(rows, (*t4, bar), words)
            if meets_rule(f, alone):
                fine.append(((*t4, bar), f, other_phrases_right(rows, (*t4, bar), words)))
        if not fine:
            print(f"{bar:.2f}: no thresholds meet the rule")
            continue
        t, f, other = max(fine, key=lambda x: x[1][0])
        kept = [x for x in fine if x[2] >= floor]
        guard = "guard met" if other >= floor else f"guard not met; {len(kept)} choices meet it"
        print(
            f"{bar:.2f}, the rule's best",
            " ".join(f"{v:.2f}" for v in t[:4]),
            "|",
            " ".join(f"{v:.1%}" for v in f),
            f"| {other:.1%} ({guard})",
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--folds", type=Path, required=True, help="train_keywords.py --fold-dir")
    parser.add_argument("--cache", type=Path, required=True, help="a JSON file of decodes")
    parser.add_argument("--root", type=Path, default=None)
    parser.add_argument("--of", type=int, default=3, help="train_keywords.py --folds")
    parser.add_argument("--top", type=int, default=20, help="how many choices to print")
    parser.add_argument("--all", action="store_true", help="print the whole grid")
    parser.add_argument(
        "--decode-only", action="store_true", help="only fill the cache of pocketsphinx decodes"
    )
    parser.add_argument(
        "--drop-variant",
        action="append",
        default=[],
        help="an accent variant to leave out of pocketsphinx's decodes, AE:AH (use a new --cache)",
    )
    parser.add_argument(
        "--enrolment",
        type=float,
        nargs=4,
        default=None,
        metavar=("ACCEPT", "REJECT", "AGREE", "DISAGREE"),
        help="at these thresholds, what enrolling the classifier buys, per enrolment weight",
    )
    parser.add_argument(
        "--enrolled-acceptance",
        action="store_true",
        help="choose the enrolled acceptance (RecognizerConfig.keyword_enrolled_*) on the "
        "tuning speakers' enrolment",
    )
    parser.add_argument(
        "--phrase-confidence",
        type=float,
        nargs="+",
        default=None,
        metavar="BAR",
        help="what RecognizerConfig.keyword_phrase_confidence at these bars does",
    )
    parser.add_argument(
        "--mix",
        type=float,
        nargs="+",
        default=None,
        metavar="WEIGHT",
        help="the rule's best thresholds with the second head's probabilities at these weights "
        "(keywords.PretrainedHead.mix)",
    )
    parser.add_argument(
        "--min-clips",
        type=int,
        default=6,
        help="--enrolment, --enrolled-acceptance: enrol the tuning speakers with this many "
        "in-vocabulary clips",
    )
    args = parser.parse_args()
    data = rows(args)
    if args.decode_only:
        return
    model = next(m for m in map(load_model, sorted(args.folds.glob("fold*.npz"))) if m)
    words = set(model.words)
    real = [r for r in data if r["real"]]
    print(
        f"{len(real)} real tuning clips ({sum(r['truth'] is None for r in real)} outside the "
        f"vocabulary), {len(data) - len(real)} synthesized, each heard by a fold that left it out"
    )
    print(
        "accept reject agree disagree | real: right wrong OOV-rejected | "
        "synthesized: right wrong OOV-rejected"
    )
    alone = figures(data, ALONE, words)
    print("pocketsphinx alone |", " ".join(f"{v:.1%}" for v in alone))
    ship = shipped()
    row = " ".join(f"{v:.1%}" for v in figures(data, ship, words))
    print("shipped", " ".join(f"{v:.2f}" for v in ship), "|", row)
    for real in (True, False):
        inside = [r for r in data if r["real"] == real and r["truth"] is not None]
        best = float(np.mean([r["best"] == r["truth"] for r in inside]))
        print(f"pocketsphinx's best phrase, {'real' if real else 'synthesized'}: {best:.1%}")
    table = [(t, figures(data, t, words)) for t in GRID]
    # The choice: most real words accepted and right among the thresholds that meet the rule.
    ok = [(t, f) for t, f in table if meets_rule(f, alone)]
    for t, f in sorted(ok, key=lambda tf: -tf[1][0])[: args.top]:
        print(" ".join(f"{v:.2f}" for v in t), "|", " ".join(f"{v:.1%}" for v in f))
    if args.mix:
        mixes(data, args.mix, words, alone, args.top)
    if args.phrase_confidence:
        phrase_confidence(data, args.phrase_confidence, words)
    if args.enrolment:
        for weight in (0.0, 4.0, 8.0, 12.0, 16.0, 24.0, 32.0, 48.0, 64.0):
            f, speakers = enrolment(data, tuple(args.enrolment), words, weight, args.min_clips)
            print(
                f"enrolment weight {weight:g} ({speakers} speakers): right {f[0]:.1%} wrong "
                f"{f[1]:.1%}, their OOV clips rejected {f[2]:.1%}"
            )
    if args.enrolled_acceptance:
        enrolled = enrolled_rows(
            data, json.loads(args.cache.read_text()), args.cache, args.min_clips
        )
        t = ship
        n = {k: sum(r["kind"] == k for r in enrolled) for k in ("said", "own", "other")}
        print(
            f"enrolled tuning speakers ({n['said']} of their words heard, {n['own']} of their "
            f"own stray clips, {n['other']} of other speakers'): right wrong own-stray-rejected "
            "others-stray-rejected"
        )
        before = enrolled_figures(enrolled, t, words, None)
        print("without enrolled acceptance |", " ".join(f"{v:.1%}" for v in before))
        grid3 = itertools.product(
            (0.9, 0.91, 0.92, 0.93, 0.94, 0.95, 0.96, 2.0),
            (0.0, 0.1, 0.2, 0.3, 0.4),
            (-1.0, 0.84, 0.86, 0.87, 0.88, 0.89, 0.9),
        )
        results = [(e, enrolled_figures(enrolled, t, words, e)) for e in grid3]
        # The rule: most words accepted and right with at most 3% accepted wrong and at least
        # 90% of the speakers' own stray clips and of other speakers' rejected; where nothing
        # meets 90% for their own, no fewer of them rejected than without.
        own = min(0.9, before[2])
        fine = [(e, f) for e, f in results if f[1] <= 0.03 and f[2] >= own and f[3] >= 0.9]
        print(f"similar accept dissimilar (own stray words rejected >= {own:.1%}) | right wrong ")
        print("own-rejected others-rejected | synthesized tuning voices' other phrases right")
        for e, f in sorted(fine, key=lambda ef: (-ef[1][0], -ef[1][2] - ef[1][3]))[: args.top]:
            synth = other_phrases(data, t, words, e)
            print(" ".join(f"{v:.2f}" for v in e), "|", " ".join(f"{v:.1%}" for v in f), "|",
                  f"{synth:.1%} (without: {other_phrases(data, t, words, None):.1%})")  # fmt: skip
    if args.all:
        for t, f in table:
            print(" ".join(f"{v:.2f}" for v in t), "|", " ".join(f"{v:.1%}" for v in f))


if __name__ == "__main__":
    main()
