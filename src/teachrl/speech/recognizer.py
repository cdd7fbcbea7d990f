"""Recognize one utterance of the teaching vocabulary with pocketsphinx, with a confidence.

How it decodes (each step was chosen on a tuning corpus of espeak-ng voices, the keyword
classifier on real tuning speakers; what each step measured is in docs/voice.md, "How the
recognizer's settings were chosen"):

0. The keyword classifier (``keywords``: a small CNN trained on real people saying the isolated
   command words up, down, left, right, stop, forward, backward) hears the utterance first. When
   it is sure of one of its words, that is the result and pocketsphinx is not run; later, it
   can veto pocketsphinx's choice of one of its words, or confirm it (``RecognizerConfig
   .keyword_*``). Other phrases are pocketsphinx's alone. After enrolment it is surer of an
   enrolled word said like the speaker's own clips of it, and bars one said unlike them
   (``keyword_enrolled_*``).

1. Resample to 16 kHz (FFT, no aliasing), mix down, scale the peak to a fixed level and add a
   faint noise floor ("dither", -60 dBFS): synthesized speech has perfectly silent stretches whose
   log energies wreck the cepstral features. Before that, cut excess silence, to 0.04 s ahead of
   the speech and 0.4 s after (``audio.speech_bounds``): the shape of the recordings it was tuned
   on; a recording with long silences, or an utterance cut from a stream, is heard worse
   otherwise.
2. Search a JSGF grammar generated from the vocabulary, with a wider word beam (1e-48).
3. When the best path stops inside a phrase (pocketsphinx then returns a partial phrase such as
   "move"), take the first complete phrase from the n-best list instead. Unless the grammar's
   choice is confident, rescore the n-best phrases with a small learned linear scorer (grammar
   rank and path score, and the phone-loop match distance of ``phonematch``; ``RESCORE_*``);
   when the grammar is unsure, decode again with the front end's frequency warped (0.9, 1.1:
   speaker normalization) and pool the n-best lists of all decodes in the rescorer.
4. Confidence: decode the same audio with a phone loop (allphone search, the "garbage" model,
   with a light phone-bigram weight so it writes down what it hears) and compare: the per-frame
   log-likelihood ratio of the phrase path over the free phone path is high when the audio
   really is that phrase and low for other words and noise, and so is the phone loop's nearness
   to the phrase's pronunciation. A logistic function of both, fitted on in-vocabulary vs
   out-of-vocabulary utterances, maps them to 0..1.
5. Speaker adaptation (``adaptation``): an accepted utterance is aligned to its phrase, and after
   10, 20 and 40 of them the acoustic model's means are fitted to the speaker (MLLR, then MAP)
   and the decoders rebuilt on them. Nothing is labelled: the recognizer learns from what it
   heard with confidence.
"""

from __future__ import annotations

import functools
import itertools
import json
import math
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.core.vocabulary import Meaning, MeaningKind, Vocabulary
from teachrl.errors import UserError, require
from teachrl.speech.adaptation import AdaptationConfig, SpeakerAdapter
from teachrl.speech.audio import (
    MODEL_RATE,
    Audio,
    float_to_pcm16,
    pcm16_to_float,
    read_wav,
    resample,
    speech_bounds,
)
from teachrl.speech.grammar import UnknownWordError, jsgf_grammar, missing_words
from teachrl.speech.keywords import (
    ENROLLED_ACCEPT,
    ENROLLED_DISSIMILAR,
    ENROLLED_SIMILAR,
    ENROLMENT_WEIGHT,
    OTHER,
    WEIGHTS,
    KeywordModel,
    KeywordSpeaker,
    load_model,
)
from teachrl.speech.loudness import IntensityConfig, intensity, loudness_dbfs
from teachrl.speech.phonematch import phones_heard, phrase_distance
from teachrl.speech.sphinx import add_pronunciations, run_utterance

#: pocketsphinx reports 100 feature frames per second.
FRAMES_PER_SECOND = 100
#: Recordings longer than this (seconds) are cut into utterances by the Endpointer instead of
#: decoded as one (:meth:`Recognizer.recognize_recording`). One search over a whole recording
#: costs more than its length and grows with its square (room noise: 2 s decoded in 0.25 s, 5 s
#: in 1.3 s, 10 s in 4.8 s, 20 s in 20 s); a spoken command with the silences of a recording
#: around it is well under 5 s.
LONG_RECORDING = 5.0
#: Bytes per chunk when a recording is fed to the Endpointer (0.1 s at 16 kHz).
STREAM_CHUNK = 3200

#: The n-best rescorer: a conditional logit over the complete phrases of the n-best list, fitted
#: on the tuning corpus (``corpus.TUNING_VOICES``: 11 voices accent-disjoint from the held-out
#: ones, 130/160/190 wpm, clean and 20 dB noise, 2,046 utterances; L2 10, features and gate chosen
#: under leave-one-voice-out cross-validation). When the grammar's confidence is below
#: RESCORE_AGAIN_BELOW, the grammar search is run again with the frequency warps of
#: RESCORE_WARPS (speaker normalization: a vocal tract longer or shorter than the model's), and
#: the candidates are the phrases of all the n-best lists. Each decode adds to a phrase's score:
#: RESCORE_BEST if it is that decode's complete best path, RESCORE_FIRST if it is its first
#: complete n-best phrase, RESCORE_GRAMMAR times its path score relative to that decode's best
#: n-best phrase (10 x log ratio, floored at -6; the floor when absent), RESCORE_ABSENT when it is
#: absent from that decode's list, and a (negative) weight times its phone-loop match distance
#: (``phonematch.phrase_distance``; a smaller weight when that decode's best path stopped inside a
#: phrase). Without the second decodes the first one's terms count for all three (the same
#: choice as one decode's terms). The grammar's choice stands when its confidence is at least
#: RESCORE_KEEP_CONFIDENCE, a guard for clear speech the phone loop mishears. Tuning voices, each
#: left out in turn (phone costs fixed): grammar alone 89.3%; one decode 93.55% at 0.995; with the
#: warped decodes 93.84% (second decodes on 48% of the utterances). Refitted with the filler
#: words on the real tuning speakers and the synthesized tuning voices (160 wpm, clean) together,
#: each half of the weight (``benchmarks/refit_rescorer.py``; folds by speaker or voice): real
#: 66.4% -> 71.4% best phrase, synthesized 91.5% -> 91.5% (the espeak-only weights were 0.368,
#: 0.332, 0.150, 0.431, -0.311, -0.191: real speech trusts the phone loop's distance less).
RESCORE_KEEP_CONFIDENCE = 0.995
RESCORE_AGAIN_BELOW = 0.97
RESCORE_WARPS = (0.9, 1.1)
RESCORE_BEST = 0.18
RESCORE_FIRST = 0.455
RESCORE_GRAMMAR = 0.254
RESCORE_ABSENT = 0.558
RESCORE_DIST = -0.167
RESCORE_DIST_PARTIAL = -0.116
#: The floor of the grammar-score term (a phrase far down the n-best list loses no more).
RESCORE_GRAMMAR_FLOOR = -6.0


def _logit(p: float) -> float:
    p = min(max(p, 1e-6), 1.0 - 1e-6)
    return math.log(p / (1.0 - p))


#: The features of the final confidence, each a function of a decode's ``evidence``
#: (``Recognition.evidence``); their weights are ``RecognizerConfig.confidence_weights``.
CONFIDENCE_FEATURES: dict[str, Callable[[Mapping[str, float]], float]] = {
    "llr": lambda e: e["llr"],
    "distance": lambda e: e["distance"],
    "grammar": lambda e: _logit(e["grammar_confidence"]),
    "margin": lambda e: min(max(e["margin"], -3.0), 3.0),
    "candidates": lambda e: math.log(max(e["candidates"], 1.0)),
    "heard_per_phone": lambda e: e["heard_phones"] / max(e["phones"], 1.0),
    "frames_per_phone": lambda e: e["speech_frames"] / max(e["phones"], 1.0) / 10.0,
    "partial": lambda e: e["partial"],
    "phones": lambda e: e["phones"],
    "rescored": lambda e: e["rescored"],
    "filler_gap": lambda e: e.get("filler_gap", RESCORE_GRAMMAR_FLOOR),
    "filler_won": lambda e: e.get("filler_won", 0.0),
}


#: Filler words (``RecognizerConfig.fillers``): common words a teacher says while teaching that
#: mean nothing to the robot, searched alongside the phrases; when one wins, the utterance is
#: rejected. Chosen on the real tuning speakers (``speech.real``; in-vocabulary best phrase /
#: out-of-vocabulary words rejected): none 72.8% / 56.9%; 19 conversational words 64.0% / 87.8%
#: (85% of the out-of-vocabulary words *not* in the list rejected as well: the fillers are a
#: garbage model, not a list); with the digits 62.9% / 90.3%. "so", "now", "thanks" and "wait"
#: were dropped: on the tuning speakers each took as many in-vocabulary words as it caught
#: words outside; "oh" too, which took 13 of the 52 real "up"s (and 3 of the 11 synthesized
#: tuning voices' "up"s). Those figures are for a filler's win rejecting outright; now it
#: enters the calibrated confidence instead, so that the best phrase is still reported.
FILLERS = (
    "yes", "no", "okay", "go", "on", "off", "well", "yeah", "hey", "hi", "hello",
    "please", "sure", "alright",
    "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "zero", "ten",
)  # fmt: skip


#: The default acceptance threshold (``RecognizerConfig.min_confidence``).
DEFAULT_MIN_CONFIDENCE = 0.5


@dataclass(frozen=True)
class RecognizerConfig:
    """How utterances are decoded and when a result is trusted."""

    min_confidence: float = DEFAULT_MIN_CONFIDENCE
    """Results below this calibrated confidence are rejected (no text, never a reward)."""
    nbest: int = 50
    """How many n-best paths to search for a complete phrase when the best path is partial."""
    peak_level: float = 0.5
    """The peak the signal is scaled to before decoding, so recognition ignores input level."""
    dither_dbfs: float = -60.0
    """The faint noise floor added before decoding (None-like: -inf disables it)."""
    wbeam: float = 1e-48
    """pocketsphinx word-exit beam, wider than the default 7e-29 (docs/voice.md)."""
    confidence_slope: float = 2.042
    """Logistic slope on the phrase-vs-phone-loop log-likelihood ratio (per 1000 frames)."""
    confidence_distance: float = -1.721
    """Logistic slope on the phrase's phone-loop match distance per phone: a phrase the phone loop
    did not hear is doubtful however well the grammar path scores."""
    confidence_offset: float = 6.708
    """Logistic offset; with the slopes, fitted on the tuning corpus: right in-vocabulary results
    against wrong ones and out-of-vocabulary words (16 words, none of the benchmark's, weighted 3x),
    each voice left out in turn."""
    fillers: tuple[str, ...] = FILLERS
    """Words outside the vocabulary that compete with its phrases in the grammar search (a
    garbage model of what a teacher says that means nothing here: "yes", "okay", ...,
    :data:`FILLERS`). When a filler wins, the best phrase of the n-best list is still the
    hypothesis, but the confidence (``confidence_weights``: the filler's win and its margin
    are features) rejects it; with no phrase in the list, it is rejected outright."""
    confidence_weights: Mapping[str, float] | None = None
    """Weights of :data:`CONFIDENCE_FEATURES` (and ``"offset"``) for the final confidence;
    None: the two-term logistic above (which also gates the rescorer, whatever this is)."""
    silence_dbfs: float = -55.0
    """Input quieter than this holds no speech: confidence 0."""
    trim_silence: bool = True
    """Cut excess silence: keep 0.04 s ahead of the speech and 0.4 s after it, where more than
    0.3 s would go (``audio.speech_bounds``), the shape of the recordings the recognizer was
    tuned on, so a recording with room noise around the words is heard as a tight one
    (``bench_speech.py --padded`` measures it); tight recordings are left as they are."""
    extra_pronunciations: Mapping[str, str] = field(default_factory=dict)
    """Pronunciations (CMU phones) for words the dictionary lacks, e.g. {"robo": "R OW B OW"}."""
    phone_variants: tuple[tuple[str, str], ...] = (
        ("AE", "AH"),
        ("UH", "OW"),
        ("AA", "OW"),
        ("ER", "AH"),
    )
    """Phone substitutions that add accent pronunciations of vocabulary words (British "bad" has
    an open, central vowel that the US model hears as AH; the model hears the espeak-ng vowels of
    "good" and "not" as OW; non-rhotic accents say "backwards" with a schwa, B AE K W AH D Z);
    each (from, to) adds a variant (which ones, and why not AE->AA: docs/voice.md)."""
    phone_loop_lw: float = 1.5
    """Language-model weight of the phone loop (the grammar keeps the model's 6.5): at 6.5 the
    phone bigram makes the loop hear too few phones ("down" as "OW IY"), so its match distance
    tells phrases apart less well (docs/voice.md)."""
    rescore: bool = True
    """Choose among the n-best phrases with the learned rescorer (``RESCORE_*``, when the
    phone-match weight is 0); False keeps the grammar's best path or first complete phrase."""
    rescore_weights: tuple[float, float, float, float, float, float] = (
        RESCORE_BEST,
        RESCORE_FIRST,
        RESCORE_GRAMMAR,
        RESCORE_ABSENT,
        RESCORE_DIST,
        RESCORE_DIST_PARTIAL,
    )
    """The rescorer's weights (``RESCORE_*``: best path, first complete phrase, path score,
    absent, phone-loop distance, distance when the best path is partial)."""
    rescore_keep_confidence: float = RESCORE_KEEP_CONFIDENCE
    """The grammar's choice stands, unrescored, when its confidence is at least this."""
    warps: tuple[float, ...] = RESCORE_WARPS
    """Frequency warps (pocketsphinx ``warp_params``, inverse linear) of the second grammar
    decodes that the rescorer pools when the grammar is unsure (speaker normalization); ()
    decodes once."""
    decode_again_below: float = RESCORE_AGAIN_BELOW
    """Decode again with ``warps`` when the grammar's confidence is below this (the grammar
    search costs a quarter of the phone loop, so the second decodes are cheap)."""
    decoder_options: Mapping[str, Any] = field(default_factory=dict)
    """Any further pocketsphinx options (e.g. {"beam": 1e-60}), for experiments."""
    intensity: IntensityConfig = field(default_factory=IntensityConfig)
    """How loudness and speaking rate become an intensity factor."""
    keywords: bool = True
    """Hear the isolated words that real people recorded (up, down, left, right, stop, forward,
    backward) with the keyword classifier as well (``keywords``: a small CNN trained on the real
    tuning speakers, ``data/keywords.npz``): when it is sure of one of its words
    (``keyword_accept``), that word is the result and pocketsphinx is not run; otherwise it may
    reject or confirm pocketsphinx's choice (``keyword_reject``, ``keyword_agree``,
    ``keyword_disagree``). Phrases it does not know, and speech longer than
    ``keywords.MAX_SPEECH``, are pocketsphinx's alone."""
    keyword_accept: float = 0.4
    """The classifier's probability of its word at which that word is the result. This and the
    three below were chosen on the real tuning speakers and synthesized tuning voices, each heard
    by a classifier trained without them (``benchmarks/calibrate_keywords.py``, docs/voice.md)."""
    keyword_reject: float = 0.8
    """The classifier's probability of ``keywords.OTHER`` at which pocketsphinx's choice of one
    of the classifier's words is rejected."""
    keyword_agree: float = 0.4
    """The classifier's probability of pocketsphinx's choice, when it is also the classifier's
    own first choice, at which that choice is accepted whatever pocketsphinx's confidence."""
    keyword_disagree: float = 0.3
    """The classifier's probability of its first choice at which pocketsphinx's choice of
    another phrase is rejected (the best phrase is still reported)."""
    keyword_phrase_confidence: float = 0.0
    """The confidence that pocketsphinx's choice of a phrase the classifier does not know (a
    qualifier, a control, a multi-word command) needs when the utterance is short enough for
    the classifier to hear (an isolated word: most stray words are); 0: ``min_confidence``, as
    for every phrase. On the real tuning speakers two thirds of the stray words accepted were
    such phrases ("off" as "good", "seven" as "bad"), so a stricter bar rejects more stray
    words, at the cost of the qualifiers it also rejects, which the real set cannot measure;
    off by default (``benchmarks/calibrate_keywords.py --phrase-confidence``, docs/voice.md)."""
    keyword_enrolment: float = ENROLMENT_WEIGHT
    """How far an enrolled speaker's own clips move the classifier toward the words they
    enrolled (``keywords.KeywordSpeaker``; 0: enrolment adapts pocketsphinx alone)."""
    keyword_enrolled_acceptance: bool = False
    """Off by default since the twentieth stop (docs/voice.md: on the tuning speakers it never
    gained more than one word, within what they tell apart, and four held-out looks found it
    cost 2.9-4.8 points). On: after enrolment, accept and reject the classifier's words by
    how near an utterance is to the speaker's own enrolled clips of them
    (``keyword_enrolled_*``): an enrolled word whose utterance is at least
    ``keyword_enrolled_similar`` near them (cosine of the classifier's embeddings,
    ``keywords.KeywordSpeaker.similarity``) is accepted at ``keyword_enrolled_accept`` instead
    of ``keyword_accept``; one under ``keyword_enrolled_dissimilar`` cannot be the result
    (neither the classifier's alone nor pocketsphinx's choice; another phrase is still
    pocketsphinx's to hear). Off: enrolment moves the classifier's scores
    (``keyword_enrolment``) and the thresholds stay the un-enrolled ones. Words the speaker did
    not enrol, and speakers not enrolled, are heard as before."""
    keyword_enrolled_similar: float = ENROLLED_SIMILAR
    """The similarity to the speaker's own clips of a word at which it is accepted at
    ``keyword_enrolled_accept`` (chosen on the tuning speakers' enrolment: docs/voice.md)."""
    keyword_enrolled_accept: float = ENROLLED_ACCEPT
    """The classifier's probability at which an enrolled word said like the speaker's own clips
    of it is the result."""
    keyword_enrolled_dissimilar: float = ENROLLED_DISSIMILAR
    """The similarity under which the classifier's first word, an enrolled one, cannot be the
    result (the utterance is unlike the speaker's own clips of it: most likely a stray word)."""
    keyword_weights: Path | None = None
    """The classifier's weights file (None: the shipped ``data/keywords.npz``); the benchmarks
    pass the fold models that did not see a tuning speaker."""
    adaptation: AdaptationConfig | None = field(default_factory=AdaptationConfig)
    """Speaker adaptation (``adaptation``): after enough accepted utterances, fit the acoustic
    model to the speaker, unsupervised; None decodes every utterance with the model as shipped."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ValueError(f"min_confidence must be in [0, 1], not {self.min_confidence}")
        if self.nbest < 0:
            raise ValueError("nbest must be >= 0")
        if not 0.0 < self.peak_level <= 1.0:
            raise ValueError("peak_level must be in (0, 1]")
        if any(w <= 0 for w in self.warps):
            raise ValueError("warps must be positive")
        if not 0.0 < self.wbeam < 1.0:
            raise ValueError("wbeam must be in (0, 1)")
        if self.confidence_slope <= 0:
            raise ValueError("confidence_slope must be positive")
        if self.phone_loop_lw <= 0:
            raise ValueError("phone_loop_lw must be positive")
        keyword_thresholds = (
            self.keyword_accept,
            self.keyword_reject,
            self.keyword_agree,
            self.keyword_disagree,
        )
        if any(t < 0.0 for t in (*keyword_thresholds, self.keyword_enrolment)):
            raise ValueError("the keyword_* thresholds and weight must be >= 0")
        if not -1.0 <= self.keyword_enrolled_dissimilar <= self.keyword_enrolled_similar <= 1.0:
            raise ValueError(
                "keyword_enrolled_dissimilar <= keyword_enrolled_similar, both in [-1, 1]"
            )
        if not 0.0 <= self.keyword_enrolled_accept <= 1.0:
            raise ValueError("keyword_enrolled_accept must be in [0, 1]")
        if not 0.0 <= self.keyword_phrase_confidence <= 1.0:
            raise ValueError("keyword_phrase_confidence must be in [0, 1]")


@dataclass(frozen=True)
class Recognition:
    """What was heard in one utterance and what it means.

    Attributes:
        text: the recognized vocabulary phrase, or None when nothing was accepted.
        meaning: its meaning, or None.
        confidence: calibrated 0..1 confidence in ``best``.
        best: the best phrase hypothesis even when rejected ("" when there was none).
        nbest: distinct complete phrases from the n-best list, best first.
        loudness: RMS level of the utterance in dBFS.
        intensity: the reward scale from loudness and speaking rate.
        phones_per_second: speaking rate of the recognized phrase (None when unknown).
        duration: length of the audio in seconds.
        decode_seconds: processing time (wall clock), for the real-time factor.
        decode_cpu_seconds: the CPU time of that processing (the decoding thread's): the
            real-time factor a core of its own would give, on a machine other work shares.
        evidence: what the confidence was computed from (``llr``: the per-frame log-likelihood
            ratio of the phrase over the phone loop, x1000; ``distance``: the phone loop's match
            distance to the phrase, per phone; ...), for calibrating it; empty when nothing was
            decoded.
    """

    text: str | None
    meaning: Meaning | None
    confidence: float
    best: str
    nbest: tuple[str, ...]
    loudness: float
    intensity: float
    phones_per_second: float | None
    duration: float
    decode_seconds: float
    decode_cpu_seconds: float = 0.0
    evidence: Mapping[str, float] = field(default_factory=dict, compare=False)

    @property
    def kind(self) -> str:
        """``qualifier``, ``command``, ``control`` or ``none``."""
        return self.meaning.kind.value if self.meaning is not None else "none"

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (what ``teachrl hear --json`` prints)."""
        m = self.meaning
        return {
            "text": self.text,
            "kind": self.kind,
            "reward": m.reward if m is not None and m.kind is MeaningKind.QUALIFIER else None,
            "command": str(m.command) if m is not None and m.command is not None else None,
            "control": m.control if m is not None else None,
            "confidence": round(self.confidence, 4),
            "best": self.best,
            "nbest": list(self.nbest),
            "loudness": round(self.loudness, 2),
            "intensity": round(self.intensity, 3),
            "duration": round(self.duration, 3),
        }


def _word(token: str) -> str:
    """``close(2)`` -> ``close``: pocketsphinx marks alternative pronunciations."""
    return token.split("(")[0]


def _is_word(token: str) -> bool:
    return not (token.startswith("<") or token.startswith("[") or token.startswith("+"))


def _clean(hypstr: str) -> str:
    return " ".join(_word(t) for t in hypstr.split() if _is_word(t))


def _log_score(score: float) -> float:
    # The bindings report path scores as probabilities normalized per frame; in logs they add.
    return math.log(max(score, 1e-300))


class Recognizer:
    """A pocketsphinx decoder for one vocabulary; thread-safe (one utterance at a time).

    Args:
        vocabulary: the phrases to recognize; the grammar is generated from it.
        config: decoding and confidence settings.

    Raises:
        MissingExtraError: pocketsphinx is not installed.
        UnknownWordError: a vocabulary word has no pronunciation (the message names it).
    """

    def __init__(self, vocabulary: Vocabulary, config: RecognizerConfig | None = None) -> None:
        ps: Any = require("pocketsphinx", "speech")
        self.vocabulary = vocabulary
        self.config = config or RecognizerConfig()
        self._ps = ps
        self._options = {"wbeam": self.config.wbeam, **dict(self.config.decoder_options)}
        self._means: Path | None = None  # the speaker-adapted means, once fitted
        self._filler_score: float | None = None  # the last n-best list's best filler path
        self.last_rescored: tuple[list[tuple[str, dict[str, float]]], dict[str, float]] | None
        self.last_rescored = None
        self._build()
        missing = missing_words(vocabulary.words, self._decoder.lookup_word)
        if missing:
            raise UnknownWordError(missing)
        if unknown := missing_words(self.config.fillers, self._decoder.lookup_word):
            raise ValueError(f"filler words without a pronunciation: {unknown}")
        self._phones = {w: len(self._decoder.lookup_word(w).split()) for w in vocabulary.words}
        self._pronunciations = {
            p: [
                sum(c, ())
                for c in itertools.product(*(self._word_pronunciations(w) for w in p.split()))
            ]
            for p in vocabulary.phrases
        }
        self._keywords: KeywordModel | None = None
        if self.config.keywords:
            weights = self.config.keyword_weights
            self._keywords = load_model(WEIGHTS if weights is None else weights)
            if weights is not None and self._keywords is None:
                raise UserError(f"no keyword classifier at {weights}")
            if self._keywords is not None and not self._keywords.second_head_hears:
                self.config = network_alone(self.config)
                if self._keywords.pretrained is not None:
                    _note_missing_embedding()
        # The classifier's words that are phrases of this vocabulary (a vocabulary without them
        # is pocketsphinx's alone).
        self._keyword_words = (
            tuple(w for w in self._keywords.words if w in vocabulary.phrases)
            if self._keywords is not None
            else ()
        )
        # What enrolment taught the classifier of the speaker (kept in the speaker profile).
        self._keyword_speaker = KeywordSpeaker(self._keyword_words, self.config.keyword_enrolment)
        self._adapter: SpeakerAdapter | None = None
        if self.config.adaptation is not None:
            self._adapter = SpeakerAdapter(ps, self._dictionary(), self.config.adaptation)
            if (means := self._adapter.resume()) is not None:
                self._means = means  # a returning speaker's profile
                self._build()
            if "keyword_sums" in self._adapter.extra:
                self._keyword_speaker.restore(self._adapter.extra)
        self._lock = threading.Lock()

    def _build(self) -> None:
        """Build the main decoder (grammar and phone loop) on the current means (the speaker's
        once adapted, ``_means``); the warped ones follow when needed."""
        ps = self._ps
        self._decoder = ps.Decoder(samprate=MODEL_RATE, lm=None, loglevel="FATAL", **self._settings)
        for word, phones in self.config.extra_pronunciations.items():
            self._decoder.add_word(word, phones, True)
        if missing_words(self.vocabulary.words, self._decoder.lookup_word):
            return  # __init__ reports them
        self._add_variants()
        self._decoder.add_jsgf_string("phrase", self._grammar())
        # A search reads the language-model weight when it is added, so the phone loop gets its
        # own (lighter) weight and the grammar keeps the model's.
        grammar_lw = self._decoder.config["lw"]
        self._decoder.config["lw"] = self.config.phone_loop_lw
        self._decoder.add_allphone_file("phones", ps.get_model_path("en-us/en-us-phone.lm.bin"))
        self._decoder.config["lw"] = grammar_lw
        self._warped_decoders: dict[float, Any] = {}  # built when first needed

    @property
    def _settings(self) -> dict[str, Any]:
        """The pocketsphinx options of every decoder: the configured ones, and once the speaker
        has adapted means, those and the vocabulary-only dictionary (a decoder then starts in
        0.01 s instead of 0.1 s)."""
        if self._means is None or self._adapter is None:
            return self._options
        adapted = {"mean": str(self._means), "dict": str(self._adapter.dictionary)}
        return {**self._options, **adapted}

    def _grammar(self) -> str:
        """The JSGF grammar: the vocabulary's phrases and the filler words."""
        return jsgf_grammar(self.vocabulary, fillers=self.config.fillers)

    def _dictionary(self) -> list[tuple[str, str]]:
        """Every (dictionary name, phones) of the vocabulary's words, accent variants included,
        and of the filler words."""
        words = list(self.vocabulary.words) + [
            f for f in self.config.fillers if f not in self.vocabulary.words
        ]
        return [
            (word if n == 1 else f"{word}({n})", " ".join(pron))
            for word in words
            for n, pron in enumerate(self._word_pronunciations(word), 1)
        ]

    def reset_speaker(self) -> None:
        """Forget the speaker adaptation (a new person is speaking)."""
        with self._lock:
            if self._means is not None:
                self._means = None
                self._build()
            if self._adapter is not None:
                self._adapter.reset()
            self._keyword_speaker = KeywordSpeaker(
                self._keyword_words, self.config.keyword_enrolment
            )

    @property
    def adapted(self) -> int:
        """How many speaker transforms have been fitted since the last reset (0: none)."""
        return self._adapter.transforms if self._adapter is not None else 0

    def _warped_decoder(self, warp: float) -> Any:
        """A grammar decoder like the main one with the front end's frequency warp set.

        A decoder of its own, not the main one re-initialized: re-initializing the front end
        resets its adaptive state (the noise estimate carried from one utterance to the next),
        which changed confident first decodes."""
        if warp not in self._warped_decoders:
            d = self._ps.Decoder(samprate=MODEL_RATE, lm=None, loglevel="FATAL", **self._settings)
            add_pronunciations(d, self._dictionary())
            # Front-end settings take effect only through reinit_feat (not Decoder(...)).
            d.config["warp_params"] = f"{warp:g}"
            d.reinit_feat()
            d.add_jsgf_string("phrase", self._grammar())
            d.activate_search("phrase")
            self._warped_decoders[warp] = d
        return self._warped_decoders[warp]

    def _add_variants(self) -> None:
        """Add the accent pronunciations of ``config.phone_variants`` as ``word(2)``, ..."""
        for word in self.vocabulary.words:
            base = self._decoder.lookup_word(word).split()
            known = {tuple(base)}
            n = 2
            while self._decoder.lookup_word(f"{word}({n})"):
                known.add(tuple(self._decoder.lookup_word(f"{word}({n})").split()))
                n += 1
            for old, new in self.config.phone_variants:
                for pron in list(known):
                    variant = tuple(new if p == old else p for p in pron)
                    if variant not in known:
                        self._decoder.add_word(f"{word}({n})", " ".join(variant), False)
                        known.add(variant)
                        n += 1

    def _word_pronunciations(self, word: str) -> list[tuple[str, ...]]:
        """Every pronunciation of ``word`` in the decoder's dictionary (with the variants)."""
        out, n = [], 1
        while pron := self._decoder.lookup_word(word if n == 1 else f"{word}({n})"):
            out.append(tuple(pron.split()))
            n += 1
        return out

    def _evidence(
        self, phrase: str, score: float, phone_score: float, frames: int, distance: float
    ) -> dict[str, float]:
        """What the confidence in a phrase rests on: its path score against the phone loop's
        (per 1000 frames, floored at -20) and how far the phone loop's phones are from its
        pronunciation (per phone)."""
        llr = (_log_score(score) - _log_score(phone_score)) / max(frames, 1) * 1000.0
        per_phone = distance / max(sum(self._phones[w] for w in phrase.split()), 1)
        return {"llr": max(llr, -20.0), "distance": per_phone}

    def _confidence(
        self, phrase: str, score: float, phone_score: float, frames: int, distance: float
    ) -> float:
        """The calibrated confidence in a phrase (:meth:`_evidence` through a logistic)."""
        e = self._evidence(phrase, score, phone_score, frames, distance)
        cfg = self.config
        z = cfg.confidence_slope * e["llr"] + cfg.confidence_distance * e["distance"]
        return 1.0 / (1.0 + math.exp(-min(max(z + cfg.confidence_offset, -500.0), 500.0)))

    def _decode(self, pcm: bytes, search: str) -> tuple[Any, int]:
        self._decoder.activate_search(search)
        run_utterance(self._decoder, pcm)
        return self._decoder.hyp(), self._decoder.n_frames()

    def _nbest(self, decoder: Any) -> tuple[str, float, dict[str, float]]:
        """A decoder's last best path (cleaned), its score and the complete phrases of its n-best
        list with their path scores, best first (the best filler's score, if any, is kept in
        ``_filler_score``)."""
        hyp = decoder.hyp()
        best = _clean(hyp.hypstr) if hyp is not None else ""
        score = hyp.score if hyp is not None else 0.0
        phrases = set(self.vocabulary.phrases)
        scores: dict[str, float] = {}
        fillers = set(self.config.fillers)
        self._filler_score = score if best in fillers else None
        if self.config.nbest:
            for n in decoder.nbest() or ():  # None when the search found no path
                if n is None or len(scores) >= self.config.nbest:
                    break
                text = _clean(n.hypstr)
                if text in phrases and text not in scores:
                    scores[text] = n.score
                elif text in fillers and self._filler_score is None:
                    self._filler_score = n.score
        if best in phrases and best not in scores:
            scores[best] = score
        return best, score, scores

    def _warped(self, pcm: bytes) -> list[tuple[str, dict[str, float]]]:
        """The grammar decode again at each of ``config.warps``: (best path, n-best scores)."""
        out = []
        for warp in self.config.warps:
            d = self._warped_decoder(warp)
            run_utterance(d, pcm)
            best, _, scores = self._nbest(d)
            out.append((best, scores))
        return out

    def _rescored(
        self, decodes: list[tuple[str, dict[str, float]]], distances: Mapping[str, float]
    ) -> dict[str, float]:
        """The rescorer's score of every candidate phrase, summed over the decodes."""
        candidates = list(dict.fromkeys(p for _, scores in decodes for p in scores))
        fused = dict.fromkeys(candidates, 0.0)
        w_best, w_first, w_grammar, w_absent, w_dist, w_partial = self.config.rescore_weights
        for best, scores in decodes:
            complete = best in scores
            weight = w_dist if complete else w_partial
            first = next(iter(scores), None)
            top = max((_log_score(v) for v in scores.values()), default=0.0)
            for p in candidates:
                grammar = (
                    max(10.0 * (_log_score(scores[p]) - top), RESCORE_GRAMMAR_FLOOR)
                    if p in scores
                    else RESCORE_GRAMMAR_FLOOR
                )
                fused[p] += (
                    w_best * (complete and p == best)
                    + w_first * (p == first)
                    + w_grammar * grammar
                    + w_absent * (p not in scores)
                    + weight * distances[p]
                )
        return fused

    def prepare(self, samples: np.ndarray) -> bytes:
        """16 kHz float samples -> the level-normalized, dithered PCM that is decoded."""
        x = samples.astype(np.float64)
        peak = float(np.max(np.abs(x))) if len(x) else 0.0
        if peak > 0:
            x = x * (self.config.peak_level / peak)
        if math.isfinite(self.config.dither_dbfs):
            # Seeded by the length so the same audio always decodes the same way.
            rng = np.random.default_rng(len(x))
            x = x + rng.normal(0.0, 10 ** (self.config.dither_dbfs / 20), len(x))
        return (np.clip(x, -1.0, 32767 / 32768) * 32768).astype("<i2").tobytes()

    def _decoded_pcm(self, x: np.ndarray) -> bytes:
        """16 kHz float samples -> the PCM that is decoded: trimmed to the speech (unless
        ``trim_silence`` is off), level-normalized and dithered (:meth:`prepare`)."""
        if self.config.trim_silence:
            first, end = speech_bounds(x, MODEL_RATE)
            x = x[first:end]
        return self.prepare(x)

    def enroll(self, samples: np.ndarray, rate: int, phrase: str) -> bool:
        """Learn the speaker from an utterance known to be ``phrase`` (supervised: the teacher
        was prompted for it); call :meth:`finish_enrolment` after the last one. False where the
        utterance could not be aligned to the phrase (too short, silent, another phrase).

        Raises:
            UserError: adaptation is off, or ``phrase`` is not in the vocabulary.
        """
        if self._adapter is None:
            raise UserError("enrolment needs speaker adaptation: drop --no-adapt")
        if phrase not in self.vocabulary.phrases:
            raise UserError(f"{phrase!r} is not a phrase of the vocabulary")
        x = resample(np.asarray(samples, dtype=np.float32), rate, MODEL_RATE)
        if len(x) < MODEL_RATE // 10 or loudness_dbfs(x, MODEL_RATE) < self.config.silence_dbfs:
            return False
        with self._lock:
            known = self._keywords is not None and phrase in self._keyword_words
            if known and (h := self._keywords.embed(x)) is not None:  # type: ignore[union-attr]
                self._keyword_speaker.add(phrase, h)
                self._adapter.extra = self._keyword_speaker.arrays()
            return self._adapter.enroll(self._decoded_pcm(x), phrase)

    def finish_enrolment(self) -> bool:
        """Fit the model to the enrolled utterances, rebuild the decoders on it and save the
        speaker profile (``AdaptationConfig.profile``); False when nothing was enrolled."""
        assert self._adapter is not None
        with self._lock:
            means = self._adapter.fit()
            if means is None:
                return False
            self._means = means
            self._build()
            return True

    def recognize(self, samples: np.ndarray, rate: int = MODEL_RATE) -> Recognition:
        """Recognize one utterance given as float samples in [-1, 1] at ``rate``."""
        start = (time.perf_counter(), time.thread_time())
        self.last_rescored = None
        x = resample(np.asarray(samples, dtype=np.float32), rate, MODEL_RATE)
        loud = loudness_dbfs(x, MODEL_RATE)  # whether there is speech at all (the gates below)
        # The level a qualifier's intensity is judged by is the speech's own: a push-to-talk
        # button held a second longer must not make "good" worth less.
        first, end = speech_bounds(x, MODEL_RATE, lead=0.0, trail=0.0, slack=0.0)
        spoken = loudness_dbfs(x[first:end], MODEL_RATE) if end > first else loud
        duration = len(x) / MODEL_RATE
        if len(x) < MODEL_RATE // 10:  # under 0.1 s: too short for any phrase
            return self._result(None, 0.0, (), spoken, None, duration, start)
        keyword, similarity = self._keyword_probabilities(x)
        unlike: str | None = None  # an enrolled word the utterance is unlike
        similar: float | None = None
        if keyword is not None and loud >= self.config.silence_dbfs:
            word = max(self._keyword_words, key=lambda w: keyword[w])
            similar = similarity(word)
            accept = self.config.keyword_accept
            if similar is not None and similar < self.config.keyword_enrolled_dissimilar:
                # Unlike the speaker's own clips of the word (most likely a stray word): it can
                # be neither the classifier's result nor pocketsphinx's (_keyword_check).
                unlike, accept = word, math.inf
            elif similar is not None and similar >= self.config.keyword_enrolled_similar:
                accept = self.config.keyword_enrolled_accept
            if keyword[word] >= accept:
                seconds = (end - first) / MODEL_RATE  # the stretch of speech, found above
                return self._keyword_result(x, word, keyword, spoken, seconds, duration, start)
        pcm = self._decoded_pcm(x)
        with self._lock:
            _, frames = self._decode(pcm, "phrase")
            best, score, scores = self._nbest(self._decoder)
            best_path, filler_score = best, self._filler_score
            if best in self.config.fillers and not scores:  # a filler alone: nothing meant
                return self._result(best, 0.0, (), spoken, None, duration, start)
            phrases = set(self.vocabulary.phrases)
            # Speech frames of the best path (its words, not silence): for the speaking rate.
            speech_frames = sum(
                s.end_frame - s.start_frame + 1
                for s in (self._decoder.seg() or ())
                if _is_word(s.word)
            )
            phone_hyp, _ = self._decode(pcm, "phones")
            if not scores:
                return self._result(None, 0.0, (), spoken, None, duration, start)
            heard = phones_heard(phone_hyp.hypstr) if phone_hyp is not None else ()
            phone_score = phone_hyp.score if phone_hyp is not None else 1.0
            # The grammar's own choice: its best path, or the first complete n-best phrase.
            grammar_choice = best if best in phrases else next(iter(scores))
            distances = {p: phrase_distance(self._pronunciations[p], heard) for p in scores}
            grammar_confidence = self._confidence(
                grammar_choice,
                scores[grammar_choice],
                phone_score,
                frames,
                distances[grammar_choice],
            )
            sure = grammar_confidence >= self.config.rescore_keep_confidence
            rescore = self.config.rescore and not sure
            decodes = [(best, scores)]
            if rescore and grammar_confidence < self.config.decode_again_below:
                decodes += self._warped(pcm)
                for _, more in decodes[1:]:
                    for p in more:
                        if p not in distances:
                            distances[p] = phrase_distance(self._pronunciations[p], heard)
        # What the rescorer saw, for refitting its weights (benchmarks/calibrate_*.py).
        self.last_rescored = (decodes, distances) if rescore else None
        if rescore:
            fused = self._rescored(decodes, distances)
        else:
            # The grammar's best path, or the first complete phrase of the n-best list.
            fused = {p: -i for i, p in enumerate(scores)}
            if best in phrases:
                fused[best] = 1
        best = max(fused, key=lambda p: fused[p])
        # A phrase only the warped decodes found has no path score of the first decode: the
        # confidence then takes the lowest of its list.
        score = scores.get(best, min(scores.values()))
        nbest = sorted(fused, key=lambda p: -fused[p])
        if best in nbest:
            nbest.remove(best)
        nbest.insert(0, best)
        n_phones = sum(self._phones[w] for w in best.split())
        rate_pps = n_phones / (speech_frames / FRAMES_PER_SECOND) if speech_frames else None
        evidence = {
            **self._evidence(best, score, phone_score, frames, distances[best]),
            "grammar_confidence": grammar_confidence,
            "candidates": float(len(fused)),
            "margin": fused[best] - max((v for p, v in fused.items() if p != best), default=-9.0),
            "phones": float(n_phones),
            "heard_phones": float(len(heard)),
            "speech_frames": float(speech_frames),
            "frames": float(frames),
            "partial": float(best_path not in phrases),
            "filler_won": float(best_path in self.config.fillers),
            "rescored": float(rescore),
        }
        if filler_score is not None:
            gap = 10.0 * (_log_score(filler_score) - max(_log_score(v) for v in scores.values()))
            evidence["filler_gap"] = min(max(gap, RESCORE_GRAMMAR_FLOOR), -RESCORE_GRAMMAR_FLOOR)
        weights = self.config.confidence_weights
        if weights is None:
            confidence = self._confidence(best, score, phone_score, frames, distances[best])
            if best_path in self.config.fillers:
                confidence = 0.0  # uncalibrated for fillers: a filler's win rejects outright
        else:
            z = weights.get("offset", 0.0) + sum(
                weights.get(name, 0.0) * f(evidence) for name, f in CONFIDENCE_FEATURES.items()
            )
            confidence = 1.0 / (1.0 + math.exp(-min(max(z, -500.0), 500.0)))
        # What the checks below start from, and which of them rejected it: a rejected word's
        # line says why and how sure the recognizer was before (not only the 0 it ended at).
        evidence["confidence_before_checks"] = confidence
        if keyword is not None:
            checked = self._keyword_check(best, confidence, keyword, evidence)
            if similar is not None:
                evidence["keyword_similarity"] = similar
            if best == unlike:
                checked = 0.0
            if checked < self.config.min_confidence <= confidence:
                evidence["vetoed_by_keywords"] = 1.0
            confidence = checked
        if loud < self.config.silence_dbfs:
            confidence = 0.0
            evidence["too_quiet"] = 1.0
        if self._adapter is not None:
            self._adapt(pcm, best, confidence)
        return self._result(
            best, confidence, tuple(nbest), spoken, rate_pps, duration, start, evidence
        )

    def _keyword_probabilities(
        self, x: np.ndarray
    ) -> tuple[dict[str, float] | None, Callable[[str], float | None]]:
        """The keyword classifier's probabilities for 16 kHz audio (None: no classifier, none
        of its words in the vocabulary, or not an isolated word), and how near the utterance
        is to the enrolled speaker's own clips of a word (None: not enrolled, or
        ``keyword_enrolled_acceptance`` off)."""
        if self._keywords is None or not self._keyword_words:
            return None, lambda word: None
        h = self._keywords.embed(x)
        if h is None:
            return None, lambda word: None
        pre = self._keywords.pretrained_probabilities(x)
        probs = self._keywords.probabilities_of(h, self._keyword_speaker, pre)
        if not self.config.keyword_enrolled_acceptance:
            return probs, lambda word: None
        speaker = self._keyword_speaker
        return probs, lambda word: speaker.similarity(word, h)

    def _keyword_check(
        self,
        best: str,
        confidence: float,
        keyword: Mapping[str, float],
        evidence: dict[str, float],
    ) -> float:
        """pocketsphinx's confidence in ``best`` once the keyword classifier (not sure enough of
        a word to decide alone) has had its say: 0 when it is sure the utterance is none of its
        words and pocketsphinx chose one of them (``keyword_reject``), or when it prefers
        another of its words (``keyword_disagree``); at least the acceptance threshold when its
        own first choice is pocketsphinx's (``keyword_agree``); 0 for a phrase it does not
        know under ``keyword_phrase_confidence``."""
        cfg = self.config
        top = max(self._keyword_words, key=lambda w: keyword[w])
        evidence["keyword"] = keyword[top]
        evidence["keyword_other"] = keyword[OTHER]
        before = confidence
        if best in self._keyword_words and keyword[OTHER] >= cfg.keyword_reject:
            confidence = 0.0
        elif top == best and keyword[best] >= cfg.keyword_agree:
            confidence = max(confidence, keyword[best], cfg.min_confidence)
        else:
            disagrees = top != best and keyword[top] >= cfg.keyword_disagree
            unsure = best not in self._keyword_words and confidence < cfg.keyword_phrase_confidence
            if disagrees or unsure:
                confidence = 0.0
        accepted = confidence >= cfg.min_confidence
        evidence["keyword_changed"] = float(accepted != (before >= cfg.min_confidence))
        return confidence

    def _keyword_result(
        self,
        x: np.ndarray,
        word: str,
        keyword: Mapping[str, float],
        loud: float,
        seconds: float,
        duration: float,
        start: tuple[float, float],
    ) -> Recognition:
        """The result when the keyword classifier is sure of ``word`` (pocketsphinx not run;
        the speaking rate from the ``seconds`` of speech, as :meth:`recognize` cut them)."""
        rate_pps = self._phones[word] / seconds if seconds > 0 else None
        # The classifier's own acceptance threshold decided, and it may lie under the default
        # min_confidence (keyword_accept 0.4, and an enrolled word's keyword_enrolled_accept 0.3,
        # do): the word is as sure as that default, so it is accepted there; a stricter
        # --min-confidence still asks for more.
        confidence = max(keyword[word], min(self.config.min_confidence, DEFAULT_MIN_CONFIDENCE))
        if self._adapter is not None:
            self._adapt(self._decoded_pcm(x), word, confidence)
        nbest = (word, *(w for w in sorted(self._keyword_words, key=lambda w: -keyword[w])
                         if w != word))  # fmt: skip
        evidence = {"keyword": confidence, "keyword_other": keyword[OTHER], "keyword_changed": 1.0}
        return self._result(word, confidence, nbest, loud, rate_pps, duration, start, evidence)

    def _adapt(self, pcm: bytes, phrase: str, confidence: float) -> None:
        """Learn the speaker from an utterance confident enough to be trusted unlabelled."""
        assert self._adapter is not None
        threshold = self._adapter.config.min_confidence
        if confidence < (self.config.min_confidence if threshold is None else threshold):
            return
        with self._lock:
            means = self._adapter.observe(pcm, phrase)
            if means is not None:
                self._means = means
                self._build()

    def _result(
        self,
        best: str | None,
        confidence: float,
        nbest: tuple[str, ...],
        loud: float,
        rate_pps: float | None,
        duration: float,
        start: tuple[float, float],
        evidence: Mapping[str, float] | None = None,
    ) -> Recognition:
        accepted = best is not None and confidence >= self.config.min_confidence
        meaning = self.vocabulary.lookup(best) if accepted and best else None
        return Recognition(
            text=best if accepted else None,
            meaning=meaning,
            confidence=confidence,
            best=best or "",
            nbest=nbest,
            loudness=loud,
            intensity=intensity(loud, rate_pps, self.config.intensity),
            phones_per_second=rate_pps,
            duration=duration,
            decode_seconds=time.perf_counter() - start[0],
            decode_cpu_seconds=time.thread_time() - start[1],
            evidence=evidence or {},
        )

    def recognize_pcm(self, data: bytes, rate: int = MODEL_RATE) -> Recognition:
        """Recognize raw 16-bit little-endian mono PCM bytes at ``rate``."""
        if rate <= 0:
            raise UserError(f"sample rate must be positive, not {rate}")
        return self.recognize(pcm16_to_float(data), rate)

    def recognize_file(self, path: str | Path) -> Recognition:
        """Recognize a WAV file at any common rate and channel count, as one utterance.

        Raises:
            UserError: the file is missing or not a PCM WAV file.
        """
        audio = read_wav(path)
        return self.recognize(audio.samples, audio.rate)

    def recognize_stream(
        self, chunks: Iterable[bytes], rate: int = MODEL_RATE
    ) -> Iterator[tuple[float, Recognition]]:
        """The utterances of a 16-bit mono PCM stream, cut by the Endpointer
        (``microphone.utterance_spans``), each with the second of the stream it starts at."""
        from teachrl.speech.microphone import utterance_spans

        for first, pcm in utterance_spans(chunks, rate):
            yield first / rate, self.recognize_pcm(pcm, rate)

    def recognize_recording(self, audio: Audio) -> list[tuple[float, Recognition]]:
        """A recording's utterances, each with the second it starts at.

        Up to :data:`LONG_RECORDING` seconds it is one utterance (decoded whole, as the
        recognizer was tuned); a longer one is cut into utterances by the Endpointer, as a
        stream is: decoding one search over a long stretch costs more than its length, growing
        with the square of it (20 s of room noise took 20 s), while the stream path costs about
        the same per minute however long the recording (``benchmarks/bench_long_audio.py``)."""
        if audio.duration <= LONG_RECORDING:
            return [(0.0, self.recognize(audio.samples, audio.rate))]
        pcm = float_to_pcm16(resample(audio.samples, audio.rate, MODEL_RATE))
        chunks = (pcm[i : i + STREAM_CHUNK] for i in range(0, len(pcm), STREAM_CHUNK))
        return list(self.recognize_stream(chunks, MODEL_RATE))


#: The keyword classifier's thresholds and enrolment weight for its network alone (the
#: sixteenth stop's, chosen on the tuning folds for it). The defaults of ``RecognizerConfig``
#: were chosen for the network and the second head together (``keywords.PretrainedHead``);
#: where the second head cannot hear, these replace them (the network alone at the shipped
#: defaults: 87.8% of the tuning folds' stray words rejected and 2.5% of words accepted wrong,
#: against 90.0% and 2.1% at these).
NETWORK_ALONE = {
    "keyword_accept": 0.45,
    "keyword_reject": 0.6,
    "keyword_agree": 0.4,
    "keyword_disagree": 0.3,
    "keyword_enrolment": 24.0,
}


def network_alone(config: RecognizerConfig) -> RecognizerConfig:
    """``config`` with :data:`NETWORK_ALONE` wherever it keeps a default (a value the user set
    is theirs)."""
    default = RecognizerConfig()
    kept = {k: v for k, v in NETWORK_ALONE.items() if getattr(config, k) == getattr(default, k)}
    return replace(config, **kept)


@functools.cache
def _note_missing_embedding() -> None:
    """Say once per process, on standard error, that the keyword classifier's second head
    cannot hear, and why (``speech.embedding``)."""
    from teachrl.speech.embedding import missing_reason

    print(
        f"note: the pretrained speech embedding cannot run: {missing_reason()}; the keyword "
        "classifier hears with its network alone, less well (docs/voice.md)",
        file=sys.stderr,
    )


def make_recognizer(
    vocabulary_path: str | Path | None = None,
    min_confidence: float | None = None,
    adapt: bool = True,
    speaker: str | Path | None = None,
    phrase_confidence: float | None = None,
) -> Recognizer:
    """A recognizer for a vocabulary file (default: the paper's), as ``teachrl hear`` builds it;
    ``adapt`` False hears every utterance with the model as shipped (no speaker adaptation);
    ``speaker`` is a speaker profile file to resume from and keep up to date;
    ``phrase_confidence``: ``RecognizerConfig.keyword_phrase_confidence``. A malformed file
    or a threshold outside 0..1 is a :class:`UserError`."""
    from teachrl.core.vocabulary import VocabularyError
    from teachrl.storage.vocabulary import load_vocabulary

    try:
        vocabulary = load_vocabulary(vocabulary_path)
    except VocabularyError as exc:
        raise UserError(str(exc)) from None
    return Recognizer(
        vocabulary, recognizer_config(min_confidence, adapt, speaker, phrase_confidence)
    )


def recognizer_config(
    min_confidence: float | None = None,
    adapt: bool = True,
    speaker: str | Path | None = None,
    phrase_confidence: float | None = None,
) -> RecognizerConfig:
    """The recognizer's settings from the command line's options (as :func:`make_recognizer`
    takes them; ``teach --voice`` and the console build theirs the same way).

    Raises:
        UserError: a threshold outside 0..1, naming its flag.
    """
    adaptation = AdaptationConfig(profile=Path(speaker) if speaker else None) if adapt else None
    config = RecognizerConfig(adaptation=adaptation)
    for flag, name, value in (
        ("--min-confidence", "min_confidence", min_confidence),
        ("--phrase-confidence", "keyword_phrase_confidence", phrase_confidence),
    ):
        if value is None:
            continue
        if not 0.0 <= value <= 1.0:
            raise UserError(f"{flag} must be between 0 and 1, not {value}")
        config = replace(config, **{name: value})
    return config


def hear_file(
    path: str | Path,
    vocabulary_path: str | Path | None = None,
    min_confidence: float | None = None,
) -> Recognition:
    """What ``teachrl hear FILE.wav`` does: build a recognizer, recognize one file."""
    return make_recognizer(vocabulary_path, min_confidence).recognize_file(path)


def describe(result: Recognition) -> str:
    """One line for people: what was heard, what it means, how sure and how strong."""
    if result.text is None:
        why = f"best guess {result.best!r}" if result.best else "no phrase"
        ev = result.evidence
        reasons = [
            text
            for key, text in (
                ("too_quiet", "too quiet"),
                ("filler_won", "a word outside the vocabulary fitted better"),
                ("vetoed_by_keywords", "the keyword classifier heard something else"),
            )
            if ev.get(key)
        ]
        before = ev.get("confidence_before_checks")
        sure = f"confidence {result.confidence:.2f}"
        if before is not None and before > result.confidence:
            sure += f", {before:.2f} before the checks"
        return f"(nothing accepted: {'; '.join([why, *reasons])}; {sure})"
    assert result.meaning is not None
    return (
        f"{result.text!r} -> {result.meaning.describe()}  (confidence {result.confidence:.2f}, "
        f"loudness {result.loudness:.1f} dBFS, intensity {result.intensity:.2f})"
    )


def to_json(result: Recognition) -> str:
    """The ``--json`` output: one object."""
    return json.dumps(result.to_dict())
