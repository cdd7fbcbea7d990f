"""The keyword classifier (``speech.keywords``): its shipped weights, its input, and how the
recognizer uses it on real clips of held-out speakers (never trained or tuned on)."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import replace

import numpy as np
import pytest

from teachrl.core.vocabulary import Meaning, MeaningKind, Vocabulary
from teachrl.speech.audio import MODEL_RATE, read_wav, resample
from teachrl.speech.corpus import CorpusItem
from teachrl.speech.keywords import (
    MAX_SPEECH,
    OTHER,
    WEIGHTS,
    KeywordModel,
    KeywordSpeaker,
    centre_span,
    load_model,
)
from teachrl.speech.real import RealClip, default_root, load_real
from teachrl.speech.recognizer import Recognition, Recognizer, RecognizerConfig

ROOT = default_root()


@pytest.fixture(scope="module")
def held_out() -> dict[str, list[RealClip]]:
    """The first held-out clips of each word, in index order."""
    if ROOT is None:
        pytest.skip("shared/speech-real is not beside the repo")
    out: dict[str, list[RealClip]] = defaultdict(list)
    for c in load_real(ROOT):
        if c.split == "held-out":
            out[c.text].append(c)
    return out


def test_the_shipped_weights_are_small_and_know_the_real_words() -> None:
    model = load_model()
    assert model is not None, f"{WEIGHTS} is missing: run benchmarks/train_keywords.py"
    assert WEIGHTS.stat().st_size < 300_000
    assert set(model.words) == {"up", "down", "left", "right", "stop", "forward", "backward"}
    assert model.classes[-1] == OTHER
    rng = np.random.default_rng(0)
    x = np.r_[np.zeros(4000), 0.3 * rng.normal(size=6000), np.zeros(6000)].astype(np.float32)
    p = model.probabilities(x)
    assert p is not None and abs(sum(p.values()) - 1.0) < 1e-6
    assert model.probabilities(np.zeros(16000, np.float32)) is None  # nothing to hear


def test_long_speech_is_not_an_isolated_word() -> None:
    rng = np.random.default_rng(1)
    long = 0.3 * rng.normal(size=round((MAX_SPEECH + 0.3) * MODEL_RATE))
    assert centre_span(long) is None
    short = np.r_[np.zeros(3000), 0.3 * rng.normal(size=8000), np.zeros(12000)]
    span = centre_span(short)
    assert span is not None and len(span) == MODEL_RATE
    loud = np.nonzero(np.abs(span) > 0)[0]
    assert abs((loud[0] + loud[-1]) / 2 - MODEL_RATE / 2) < 400  # the speech is centred


def test_held_out_speakers_words_accepted_and_stray_words_rejected(
    held_out: dict[str, list[RealClip]], recognizer: Recognizer
) -> None:
    model = load_model()
    assert model is not None
    inside = [c for w in ("up", "down", "left", "right", "stop") for c in held_out[w][:3]]
    outside = [c for w in ("yes", "no", "go", "on", "off") for c in held_out[w][:3]]
    top = []
    for c in inside + outside:
        a = read_wav(c.path)
        p = model.probabilities(resample(a.samples, a.rate, MODEL_RATE))
        assert p is not None
        top.append((c.text, max(p, key=lambda k: p[k])))
    right = sum(t == (w if w in model.words else OTHER) for w, t in top)
    assert right >= 0.75 * len(top), top
    heard = [(c.text, recognizer.recognize_file(c.path)) for c in inside]
    accepted = [(w, r.text) for w, r in heard if r.text == w]
    wrong = [(w, r.text) for w, r in heard if r.text not in (None, w)]
    assert len(accepted) >= 0.7 * len(inside), [(w, r.text) for w, r in heard]
    assert len(wrong) <= 2, wrong
    # Held-out speakers as a whole: 93.1% accepted and right, 1.8% wrong, 9.0% of stray words
    # taken (bench_speech_real.py, twentieth stop).
    taken = [(c.text, r.text) for c in outside if (r := recognizer.recognize_file(c.path)).text]
    assert len(taken) <= 4, taken


def test_the_classifier_decides_only_its_words_and_phrases_stay_pocketsphinxs(
    held_out: dict[str, list[RealClip]],
    recognizer: Recognizer,
    corpus: list[CorpusItem],
    vocabulary: Vocabulary,
) -> None:
    heard = [(c, recognizer.recognize_file(c.path)) for c in held_out["stop"][:5]]
    # The classifier alone decided (pocketsphinx not run: no likelihood ratio) for most of them.
    alone = [c for c, r in heard if r.text == "stop" and "llr" not in r.evidence]
    assert len(alone) >= 3, [(r.text, dict(r.evidence)) for _, r in heard]
    clip = alone[0]
    plain = Recognizer(vocabulary, replace(recognizer.config, keywords=False))
    assert "keyword" not in plain.recognize_file(clip.path).evidence
    phrases = [it for it in corpus if it.phrase in ("move down", "turn to your left", "goal")]
    for it in phrases:
        r = recognizer.recognize_file(it.path)
        assert r.best == it.phrase, (it.phrase, r.best)
    # A vocabulary without the classifier's words is pocketsphinx's alone.
    other = Vocabulary([Meaning("good", MeaningKind.QUALIFIER, 10.0)])
    alone = Recognizer(other, RecognizerConfig(adaptation=None))
    assert "keyword" not in alone.recognize_file(clip.path).evidence


def _tiny_model() -> KeywordModel:
    """A random one-convolution classifier of two words, with word centroids."""
    rng = np.random.default_rng(3)
    conv = (rng.normal(0, 0.5, (4, 1, 3, 3)).astype(np.float32), np.zeros(4, np.float32))
    head = (rng.normal(0, 0.5, (3, 8)).astype(np.float32), np.zeros(3, np.float32))
    centroids = np.abs(rng.normal(size=(2, 8)))
    centroids /= np.linalg.norm(centroids, axis=1, keepdims=True)
    return KeywordModel(("up", "down", OTHER), (conv,), head, centroids)


def _burst(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    tone = np.sin(np.arange(6000) * rng.uniform(0.05, 0.5)) * rng.normal(1, 0.3, 6000)
    return np.r_[np.zeros(5000), 0.3 * tone, np.zeros(5000)].astype(np.float32)


def test_an_enrolled_speakers_examples_move_the_classifier_toward_their_words() -> None:
    model = _tiny_model()
    a, b = _burst(1), _burst(2)
    ha = model.embed(a)
    assert ha is not None
    speaker = KeywordSpeaker(model.words, weight=8.0)
    speaker.add("up", ha)
    speaker.add("banana", ha)  # not one of its words: ignored
    plain, moved = model.probabilities(a), model.probabilities(a, speaker)
    assert plain is not None and moved is not None
    # The clip itself is nearer the speaker's "up" than the average "up": moved toward it.
    assert moved["up"] > plain["up"] + 0.01
    # Words not enrolled, and "other", keep their scores (only "up" moved).
    z0, z1 = model.scores(ha), model.scores(ha, speaker)
    assert np.allclose(z0[1:], z1[1:]) and z1[0] > z0[0]
    # Weight 0 moves nothing; the examples survive a profile round trip.
    off = KeywordSpeaker(model.words, weight=0.0)
    off.add("up", ha)
    assert model.probabilities(b, off) == model.probabilities(b)
    again = KeywordSpeaker(model.words, weight=8.0)
    again.restore(speaker.arrays())
    assert model.probabilities(b, again) == model.probabilities(b, speaker)
    assert list(again.counts) == [1.0, 0.0]


class _StubClassifier:
    """A keyword classifier whose embedding and probabilities of each utterance (told apart by
    their lengths) the test chooses: it isolates the recognizer's use of them."""

    classes = ("up", "down", "left", "right", "stop", "forward", "backward", OTHER)
    words = classes[:-1]

    def __init__(self, table: dict[int, tuple[np.ndarray, dict[str, float]]]) -> None:
        self.table = table

    def embed(self, x: np.ndarray) -> np.ndarray:
        return self.table[len(x)][0]

    def pretrained_probabilities(self, x: np.ndarray) -> None:
        return None  # no second head: the table's probabilities are the classifier's

    def probabilities_of(
        self, h: np.ndarray, speaker: object = None, pretrained: object = None
    ) -> dict[str, float]:
        probs = next(p for e, p in self.table.values() if e is h)
        return {c: probs.get(c, 0.0) for c in self.classes}


#: The thresholds the stubs' probabilities are placed against (not the shipped ones, which are
#: re-chosen whenever the classifier is retrained).
FIXED = RecognizerConfig(
    keyword_accept=0.45,
    keyword_reject=0.5,
    keyword_agree=0.2,
    keyword_disagree=0.3,
    keyword_enrolled_similar=0.95,
    keyword_enrolled_accept=0.3,
    keyword_enrolled_dissimilar=0.88,
)


def _probs(word: str, p: float, other: float) -> dict[str, float]:
    rest = (1.0 - p - other) / 6
    return {**{w: rest for w in _StubClassifier.words}, word: p, OTHER: other}


def test_enrolment_accepts_the_speakers_own_words_not_stray_ones(
    vocabulary: Vocabulary, corpus: list[CorpusItem]
) -> None:
    """An enrolled speaker's word that the classifier is unsure of (0.35, "other" at 0.55:
    rejected before enrolment) is accepted once it sounds like the speaker's own enrolled clip
    of it; a stray word scored the same way is still rejected, and with the dissimilarity bar
    on (0.88) so is one the classifier takes for that word at 0.9, because it sounds
    unlike it (keyword_enrolled_*); with the bar off (-1) the classifier's 0.9 stands; a
    phrase that is not the classifier's is heard as before."""
    item = {(c.phrase, c.voice): c for c in corpus}
    keys = [("up", "en-us"), ("stop", "en-us+f2"), ("bad", "en-us+f2"), ("good", "en-us")]
    keys.append(("up", "en-us+f2"))  # "up" as pocketsphinx hears it, unlike the speaker's
    clips = [read_wav(item[key].path) for key in keys]
    lengths = [len(resample(a.samples, a.rate, MODEL_RATE)) for a in clips]
    assert len(set(lengths)) == 5
    rng = np.random.default_rng(0)
    own = np.abs(rng.normal(size=96))
    unlike = own.copy()
    unlike[:60] = 0.0  # cosine with ``own`` well under ENROLLED_DISSIMILAR
    assert float(own @ unlike / np.linalg.norm(own) / np.linalg.norm(unlike)) < 0.8
    stub = _StubClassifier(
        {
            lengths[0]: (own, _probs("up", 0.35, 0.55)),
            lengths[1]: (unlike, _probs("up", 0.35, 0.55)),
            lengths[2]: (unlike.copy(), _probs("up", 0.9, 0.05)),
            # Not one of the classifier's words: its first word, "up", is unlike the
            # speaker's, but the phrase is pocketsphinx's to hear, enrolled or not.
            lengths[3]: (unlike.copy(), _probs("up", 0.05, 0.9)),
            lengths[4]: (unlike.copy(), _probs("up", 0.9, 0.05)),
        }
    )

    def heard(rec: Recognizer) -> list[str | None]:
        return [rec.recognize(a.samples, a.rate).text for a in clips]

    for enrolled_acceptance, bar in ((True, None), (True, -1.0), (False, None)):
        config = replace(FIXED, keyword_enrolled_acceptance=enrolled_acceptance)
        if bar is not None:
            config = replace(config, keyword_enrolled_dissimilar=bar)
        rec = Recognizer(vocabulary, config)
        rec._keywords = stub  # type: ignore[assignment]
        assert heard(rec) == [None, None, "up", "good", "up"]
        rec.reset_speaker()
        assert rec.enroll(clips[0].samples, clips[0].rate, "up")
        assert rec.finish_enrolment()
        if enrolled_acceptance and bar is None:  # the bar at 0.88
            assert heard(rec) == ["up", None, None, "good", None]
        elif enrolled_acceptance:  # no bar: the classifier's 0.9 stands
            assert heard(rec) == ["up", None, "up", "good", "up"]
        else:
            assert heard(rec) == [None, None, "up", "good", "up"]


def test_a_word_the_classifier_decides_alone_is_accepted(
    vocabulary: Vocabulary, corpus: list[CorpusItem]
) -> None:
    """A keyword_accept under min_confidence (0.45 against 0.5, as shipped until the twentieth
    stop; the stubs' thresholds keep it): a word the
    classifier is 0.47 sure of is the result, accepted, without pocketsphinx."""
    audio = read_wav(next(c for c in corpus if c.phrase == "stop").path)
    h = np.ones(96)
    n = len(resample(audio.samples, audio.rate, MODEL_RATE))
    rec = Recognizer(vocabulary, replace(FIXED, adaptation=None))
    rec._keywords = _StubClassifier({n: (h, _probs("left", 0.47, 0.1))})  # type: ignore[assignment]
    r = rec.recognize(audio.samples, audio.rate)
    assert r.text == "left" and r.confidence >= 0.5 and "llr" not in r.evidence
    # A stricter threshold than the default still asks for more.
    strict = Recognizer(vocabulary, replace(FIXED, adaptation=None, min_confidence=0.7))
    strict._keywords = rec._keywords
    assert strict.recognize(audio.samples, audio.rate).text is None


def test_similarity_to_the_speakers_own_clips() -> None:
    speaker = KeywordSpeaker(("up", "down"))
    assert speaker.similarity("up", np.ones(4)) is None
    speaker.add("up", np.array([1.0, 0.0, 0.0, 0.0]))
    speaker.add("up", np.array([0.0, 1.0, 0.0, 0.0]))
    assert speaker.similarity("up", np.array([1.0, 1.0, 0.0, 0.0])) == pytest.approx(1.0)
    assert speaker.similarity("up", np.array([0.0, 0.0, 1.0, 0.0])) == pytest.approx(0.0)
    assert speaker.similarity("down", np.ones(4)) is None
    assert speaker.similarity("banana", np.ones(4)) is None
    with pytest.raises(ValueError, match="keyword_enrolled"):
        RecognizerConfig(keyword_enrolled_dissimilar=0.95, keyword_enrolled_similar=0.9)


def test_a_stricter_bar_for_phrases_the_classifier_does_not_know(
    vocabulary: Vocabulary, corpus: list[CorpusItem]
) -> None:
    """keyword_phrase_confidence: pocketsphinx's "good" in an utterance the classifier hears
    (an isolated word, "other" at 0.9) is accepted at its own confidence with the bar off, and
    rejected (the best phrase still "good") with the bar just above that confidence. One of
    the classifier's own words is not held to the bar: a "stop" the classifier is unsure of
    (0.15: it neither decides alone, nor agrees, nor rejects) stays pocketsphinx's to accept at
    ``min_confidence``, whatever the bar."""
    good = read_wav(next(c for c in corpus if c.phrase == "good" and c.voice == "en-us").path)
    stop = read_wav(next(c for c in corpus if c.phrase == "stop" and c.voice == "en-us").path)
    n_good, n_stop = (len(resample(a.samples, a.rate, MODEL_RATE)) for a in (good, stop))
    assert n_good != n_stop
    stub = _StubClassifier(
        {
            n_good: (np.ones(96), _probs("up", 0.05, 0.9)),
            n_stop: (np.zeros(96), _probs("stop", 0.15, 0.3)),
        }
    )

    def hear(bar: float) -> tuple[Recognition, Recognition]:
        rec = Recognizer(vocabulary, replace(FIXED, adaptation=None, keyword_phrase_confidence=bar))
        rec._keywords = stub  # type: ignore[assignment]
        return rec.recognize(good.samples, good.rate), rec.recognize(stop.samples, stop.rate)

    heard, word = hear(0.0)
    assert heard.text == "good" and word.text == "stop"
    assert "keyword" in word.evidence and "llr" in word.evidence  # pocketsphinx decided it
    bar = max(heard.confidence, word.confidence) + 0.01
    assert bar <= 1.0
    strict, word = hear(bar)
    assert strict.text is None and strict.best == "good"
    assert word.text == "stop" and word.confidence < bar
    assert hear(heard.confidence - 0.01)[0].text == "good"
    with pytest.raises(ValueError, match="keyword_phrase_confidence"):
        RecognizerConfig(keyword_phrase_confidence=1.5)


def test_a_vetoed_word_says_why_and_how_sure_pocketsphinx_was(
    vocabulary: Vocabulary, corpus: list[CorpusItem]
) -> None:
    """A "stop" that pocketsphinx accepts on its own and the classifier is sure is no word of
    its (``other`` at 0.8): rejected, and the line says it was the classifier's veto and gives
    pocketsphinx's confidence before it, not only the 0.00 it ended at."""
    from teachrl.speech.recognizer import describe

    stop = read_wav(next(c for c in corpus if c.phrase == "stop" and c.voice == "en-us").path)
    n = len(resample(stop.samples, stop.rate, MODEL_RATE))
    plain = Recognizer(vocabulary, replace(FIXED, adaptation=None, keywords=False))
    alone = plain.recognize(stop.samples, stop.rate)
    assert alone.text == "stop"  # without a classifier pocketsphinx accepts it
    rec = Recognizer(vocabulary, replace(FIXED, adaptation=None))
    rec._keywords = _StubClassifier({n: (np.ones(96), _probs("stop", 0.1, 0.8))})  # type: ignore[assignment]
    vetoed = rec.recognize(stop.samples, stop.rate)
    assert vetoed.text is None and vetoed.confidence == 0.0
    line = describe(vetoed)
    assert "the keyword classifier heard something else" in line
    assert f"{vetoed.evidence['confidence_before_checks']:.2f} before the checks" in line
    assert vetoed.evidence["confidence_before_checks"] >= FIXED.min_confidence
    assert "before the checks" not in describe(alone) and "classifier" not in describe(alone)
