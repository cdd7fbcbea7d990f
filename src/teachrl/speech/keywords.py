"""A small keyword classifier for isolated words, trained on real people (``shared/speech-real``).

pocketsphinx's generic acoustic model hears short isolated words from ordinary microphones
badly (on the real tuning speakers its best phrase was right 73% of the time, and its confidence
accepted barely half of the right ones). The real recordings are many people saying exactly the
isolated command words of the vocabulary (up, down, left, right, stop, forward, backward), so a
discriminative model of those words, trained on the *tuning* speakers, is a second opinion the
generic model lacks. It is a small convolutional network over a log-mel spectrogram of the
utterance's one-second stretch of speech, with one output per word it knows and one for
anything else (``OTHER``: out-of-vocabulary words, and the vocabulary's other phrases).

The recognizer (``recognizer.Recognizer``) uses it where it has real evidence: when it is sure
of one of its words, that word is the result (and pocketsphinx is not run); otherwise it can
reject pocketsphinx's choice (the classifier is sure the utterance is none of its words, or
prefers another of them) or confirm it (both choose the same word). Everything else
(multi-word phrases, the qualifiers, speech longer than :data:`MAX_SPEECH` seconds) is
pocketsphinx's as before.

A second head (:class:`PretrainedHead`) hears the same utterance through a pretrained speech
embedding (``embedding.py``: Google's, trained on far more people than the real set holds), and
the two heads' probabilities are averaged (``PretrainedHead.mix``). Where that embedding is not
installed, the network alone decides.

The weights (``data/keywords.npz``, about 280 KB) are produced by
``benchmarks/train_keywords.py`` (torch, CPU, seeded; the command and its training time are in
docs/voice.md); inference here is plain numpy (and onnxruntime for the pretrained embedding),
so recognizing needs no torch.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.speech import embedding as pretrained_embedding
from teachrl.speech.audio import MODEL_RATE, speech_bounds

#: The output for anything that is none of the classifier's words.
OTHER = "_other_"
#: Feature frames per second, frame length and FFT size (16 kHz samples).
HOP = 160
WINDOW = 400
N_FFT = 512
#: Mel bands and their range (Hz).
N_MELS = 40
F_MIN, F_MAX = 60.0, 7600.0
#: The classifier hears this many seconds, centred on the speech.
SPAN = 1.0
#: Speech (from ``audio.speech_bounds``, lead and trail removed) longer than this is not an
#: isolated word: the classifier abstains.
MAX_SPEECH = 1.3
#: Default weights.
WEIGHTS = Path(__file__).resolve().parent.parent / "data" / "keywords.npz"


@cache
def _mel_filters() -> np.ndarray:
    """Triangular mel filters, shape (N_MELS, N_FFT // 2 + 1)."""

    def mel(f: np.ndarray | float) -> np.ndarray:
        return 2595.0 * np.log10(1.0 + np.asarray(f) / 700.0)

    def hz(m: np.ndarray) -> np.ndarray:
        return 700.0 * (10 ** (m / 2595.0) - 1.0)

    edges = hz(np.linspace(mel(F_MIN), mel(F_MAX), N_MELS + 2))
    freqs = np.fft.rfftfreq(N_FFT, 1.0 / MODEL_RATE)
    lo, mid, hi = edges[:-2, None], edges[1:-1, None], edges[2:, None]
    up = (freqs[None, :] - lo) / (mid - lo)
    down = (hi - freqs[None, :]) / (hi - mid)
    filters: np.ndarray = np.maximum(0.0, np.minimum(up, down))
    return filters


def centre_span(x: np.ndarray, seconds: float = SPAN) -> np.ndarray | None:
    """``seconds`` (the network's :data:`SPAN`; the second head's ``embedding.SPAN``) of 16 kHz
    audio centred on its speech (zero-padded), or None when the speech is longer than
    :data:`MAX_SPEECH` (not an isolated word)."""
    x = np.asarray(x, dtype=np.float32)
    if len(x) == 0:
        return None
    first, end = speech_bounds(x, MODEL_RATE, lead=0.0, trail=0.0, slack=0.0)
    if (end - first) / MODEL_RATE > MAX_SPEECH:
        return None
    return span_around(x, first, end, seconds)


def span_around(x: np.ndarray, first: int, end: int, seconds: float) -> np.ndarray:
    """``seconds`` of ``x`` (at the model's rate) centred on the speech between samples
    ``first`` and ``end``, zero-padded where ``x`` is shorter."""
    n = round(seconds * MODEL_RATE)
    start = (first + end) // 2 - n // 2
    out = np.zeros(n, np.float32)
    lo, hi = max(start, 0), min(start + n, len(x))
    out[lo - start : hi - start] = x[lo:hi]
    return out


def log_mel(span: np.ndarray) -> np.ndarray:
    """The classifier's input: a (N_MELS, frames) log-mel spectrogram of a span, normalized to
    zero mean and unit variance (so level and a constant channel gain do not matter)."""
    x = np.asarray(span, dtype=np.float64)
    x = np.append(x[0], x[1:] - 0.97 * x[:-1])  # pre-emphasis
    frames = 1 + (len(x) - WINDOW) // HOP
    idx = np.arange(WINDOW)[None, :] + HOP * np.arange(frames)[:, None]
    spec = np.abs(np.fft.rfft(x[idx] * np.hanning(WINDOW), N_FFT)) ** 2
    feats = np.log(spec @ _mel_filters().T + 1e-10).T
    feats = np.maximum(feats, feats.max() - 18.0)  # an 80 dB floor: silence is not information
    normed: np.ndarray = ((feats - feats.mean()) / (feats.std() + 1e-6)).astype(np.float32)
    return normed


def _conv3(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A 3x3 convolution with zero padding 1: x (C, H, W), w (O, C, 3, 3) -> (O, H, W)."""
    c, h, wd = x.shape
    p = np.pad(x, ((0, 0), (1, 1), (1, 1)))
    cols = np.empty((c, 3, 3, h, wd), np.float32)
    for i in range(3):
        for j in range(3):
            cols[:, i, j] = p[:, i : i + h, j : j + wd]
    out: np.ndarray = w.reshape(w.shape[0], -1) @ cols.reshape(c * 9, h * wd) + b[:, None]
    return out.reshape(w.shape[0], h, wd)


def _pool2(x: np.ndarray) -> np.ndarray:
    """2x2 max pooling (odd edges dropped)."""
    c, h, w = x.shape
    x = x[:, : h // 2 * 2, : w // 2 * 2]
    pooled: np.ndarray = x.reshape(c, h // 2, 2, w // 2, 2).max(axis=(2, 4))
    return pooled


def fold_of(group: str, folds: int) -> int:
    """Which of ``folds`` cross-validation folds of ``benchmarks/train_keywords.py --folds``
    holds ``group`` (a speaker or a synthesized voice): the fold whose model never saw it.

    >>> fold_of("george", 3) == fold_of("george", 3) < 3
    True
    """
    return hashlib.sha256(group.encode()).digest()[0] % folds


#: How far an enrolled speaker's own examples move the classifier (:class:`KeywordSpeaker`):
#: the weight of the similarity terms added to a word's score. Chosen on the tuning speakers
#: (docs/voice.md).
ENROLMENT_WEIGHT = 48.0
#: After enrolment, the classifier's first word, when the speaker enrolled it, is accepted at
#: probability ENROLLED_ACCEPT (not the usual ``keyword_accept``) when the utterance's embedding
#: is at least ENROLLED_SIMILAR (cosine) near the speaker's own clips of that word, and cannot be
#: the result (the classifier's nor pocketsphinx's) when it is under ENROLLED_DISSIMILAR: a
#: speaker says their word as they enrolled it, and their stray words, however the classifier
#: scores them, lie farther from it (:meth:`KeywordSpeaker.similarity`). Chosen on the tuning
#: speakers' enrolment (``benchmarks/calibrate_keywords.py --enrolled-acceptance``,
#: docs/voice.md; re-chosen for the classifiers of the sixteenth and twentieth stops).
ENROLLED_SIMILAR = 0.94
ENROLLED_ACCEPT = 0.3
ENROLLED_DISSIMILAR = 0.88


@dataclass(frozen=True)
class PretrainedHead:
    """The classifier's second head: a convolution across the pretrained embedding's windows
    of the :data:`embedding.SPAN` seconds around the speech (``embedding.SpeechEmbedding``),
    mean and max pooled into a linear layer with the classifier's classes, trained by
    ``benchmarks/train_keywords.py`` on the same data as the network.

    Attributes:
        conv: weights (hidden, 96, 3) and biases of the convolution (zero padding 1).
        head: weights (classes, 2 x hidden) and biases of the linear layer.
        mean, std: per embedding value, what the inputs are standardized with.
        mix: the weight of this head's probabilities in the classifier's (the network's is
            1 - mix; chosen on the tuning folds, docs/voice.md).
    """

    conv: tuple[np.ndarray, np.ndarray]
    head: tuple[np.ndarray, np.ndarray]
    mean: np.ndarray
    std: np.ndarray
    mix: float

    def scores(self, windows: np.ndarray) -> np.ndarray:
        """Class scores of one utterance's embedding windows (windows, 96)."""
        x = ((windows - self.mean) / self.std).T.astype(np.float64)  # (96, windows)
        w, b = self.conv
        p = np.pad(x, ((0, 0), (1, 1)))
        n = x.shape[1]
        h = sum(w[:, :, k] @ p[:, k : k + n] for k in range(w.shape[2])) + b[:, None]
        h = np.maximum(h, 0.0)
        v, c = self.head
        z: np.ndarray = v @ np.concatenate([h.mean(axis=1), h.max(axis=1)]) + c
        return z

    def probabilities(self, windows: np.ndarray) -> np.ndarray:
        """Each class's probability for one utterance's embedding windows."""
        z = self.scores(windows)
        p: np.ndarray = np.exp(z - z.max())
        return p / p.sum()


@dataclass(frozen=True)
class KeywordModel:
    """The trained classifier: its words (:data:`OTHER` last), its layers' weights (batch
    normalization folded into the convolutions) and, per word, the mean direction of its real
    training clips' embeddings (``centroids``, a row per word; what an enrolled speaker's own
    examples are compared against)."""

    classes: tuple[str, ...]
    convs: tuple[tuple[np.ndarray, np.ndarray], ...]
    head: tuple[np.ndarray, np.ndarray]
    centroids: np.ndarray | None = None
    pretrained: PretrainedHead | None = None
    """The second head, over the pretrained embedding (None: the network alone)."""

    @property
    def second_head_hears(self) -> bool:
        """Whether the second head takes part: the model has one and its pretrained embedding
        can run here."""
        return self.pretrained is not None and pretrained_embedding.load_embedding() is not None

    @property
    def words(self) -> tuple[str, ...]:
        """The words it knows (every class but :data:`OTHER`)."""
        return tuple(c for c in self.classes if c != OTHER)

    def embedding(self, feats: np.ndarray) -> np.ndarray:
        """The pooled output of the last convolution (what the linear layer scores) for one
        (N_MELS, frames) input."""
        x = feats[None].astype(np.float32)
        for k, (w, b) in enumerate(self.convs):
            x = np.maximum(_conv3(x, w, b), 0.0)
            if k < len(self.convs) - 1:
                x = _pool2(x)
        return np.concatenate([x.mean(axis=(1, 2)), x.max(axis=(1, 2))]).astype(np.float64)

    def logits(self, feats: np.ndarray) -> np.ndarray:
        """Class scores of one (N_MELS, frames) input."""
        return self.scores(self.embedding(feats))

    def scores(self, embedding: np.ndarray, speaker: KeywordSpeaker | None = None) -> np.ndarray:
        """Class scores of an embedding, moved toward an enrolled speaker's examples."""
        w, b = self.head
        z = np.asarray(w @ embedding + b, dtype=np.float64)
        if speaker is not None:
            z = z + speaker.shift(self, embedding)
        return z

    def embed(self, samples: np.ndarray) -> np.ndarray | None:
        """The embedding of 16 kHz audio of one utterance, or None when it is not an isolated
        word (speech longer than :data:`MAX_SPEECH`, or nothing to hear)."""
        span = centre_span(samples)
        if span is None or not np.any(span):
            return None
        return self.embedding(log_mel(span))

    def probabilities(
        self, samples: np.ndarray, speaker: KeywordSpeaker | None = None
    ) -> dict[str, float] | None:
        """Each class's probability for 16 kHz audio of one utterance, or None when it is not
        an isolated word (speech longer than :data:`MAX_SPEECH`); ``speaker``: the enrolled
        speaker's examples (:class:`KeywordSpeaker`)."""
        h = self.embed(samples)
        if h is None:
            return None
        return self.probabilities_of(h, speaker, self.pretrained_probabilities(samples))

    def pretrained_probabilities(self, samples: np.ndarray) -> np.ndarray | None:
        """The second head's probabilities (:class:`PretrainedHead`) for 16 kHz audio of one
        utterance; None without that head, without the pretrained embedding installed, or when
        the utterance is not an isolated word."""
        if self.pretrained is None or (net := pretrained_embedding.load_embedding()) is None:
            return None
        span = centre_span(samples, pretrained_embedding.SPAN)
        if span is None:
            return None
        return self.pretrained.probabilities(net.windows(span[None])[0])

    def probabilities_of(
        self,
        embedding: np.ndarray,
        speaker: KeywordSpeaker | None = None,
        pretrained: np.ndarray | None = None,
    ) -> dict[str, float]:
        """Each class's probability for an utterance's embedding (:meth:`embed`), averaged
        with the second head's (``pretrained``: :meth:`pretrained_probabilities`) when given.
        Enrolment (``speaker``) moves the network's scores only."""
        z = self.scores(embedding, speaker)
        p = np.exp(z - z.max())
        p /= p.sum()
        if pretrained is not None and self.pretrained is not None:
            p = (1.0 - self.pretrained.mix) * p + self.pretrained.mix * pretrained
        return dict(zip(self.classes, (float(v) for v in p), strict=True))

    def save(self, path: str | Path) -> None:
        """Write the weights (float32) and the class list to an ``.npz`` file."""
        arrays: dict[str, Any] = {"classes": np.array(self.classes)}
        for k, (w, b) in enumerate(self.convs):
            arrays[f"conv{k}_w"] = w.astype(np.float32)
            arrays[f"conv{k}_b"] = b.astype(np.float32)
        arrays["head_w"] = self.head[0].astype(np.float32)
        arrays["head_b"] = self.head[1].astype(np.float32)
        if self.centroids is not None:
            arrays["centroids"] = self.centroids.astype(np.float32)
        if (pre := self.pretrained) is not None:
            arrays |= {
                "pre_conv_w": pre.conv[0].astype(np.float32),
                "pre_conv_b": pre.conv[1].astype(np.float32),
                "pre_head_w": pre.head[0].astype(np.float32),
                "pre_head_b": pre.head[1].astype(np.float32),
                "pre_mean": pre.mean.astype(np.float32),
                "pre_std": pre.std.astype(np.float32),
                "pre_mix": np.float32(pre.mix),
            }
        np.savez_compressed(path, **arrays)


def _unit(v: np.ndarray) -> np.ndarray:
    out: np.ndarray = v / (np.linalg.norm(v, axis=-1, keepdims=True) + 1e-9)
    return out


class KeywordSpeaker:
    """What enrolment taught the classifier of one speaker: per word, the sum of the unit
    embeddings of the speaker's enrolled clips of it.

    A word the speaker enrolled scores ``weight x (cos(h, own) - cos(h, everyone))`` more,
    where ``own`` is the mean direction of the speaker's clips of that word and ``everyone``
    that of all the training speakers' (``KeywordModel.centroids``): an utterance nearer this
    speaker's way of saying a word than the average way is moved toward that word, one nearer
    the average is moved away. Words not enrolled, and :data:`OTHER`, are not moved.
    """

    def __init__(self, words: tuple[str, ...], weight: float = ENROLMENT_WEIGHT) -> None:
        self.words = words
        self.weight = weight
        self.sums: np.ndarray | None = None
        self.counts = np.zeros(len(words))

    def add(self, word: str, embedding: np.ndarray) -> None:
        """Add an enrolled clip of ``word`` (a word the classifier does not know is ignored)."""
        if word not in self.words:
            return
        if self.sums is None:
            self.sums = np.zeros((len(self.words), len(embedding)))
        i = self.words.index(word)
        self.sums[i] += _unit(embedding)
        self.counts[i] += 1

    def shift(self, model: KeywordModel, embedding: np.ndarray) -> np.ndarray:
        """What to add to each class score of ``model`` for an utterance's embedding."""
        z = np.zeros(len(model.classes))
        if self.sums is None or model.centroids is None or not self.weight:
            return z
        h = _unit(embedding)
        for i, word in enumerate(self.words):
            if self.counts[i] and word in model.classes:
                k = model.words.index(word)
                own = float(_unit(self.sums[i]) @ h)
                z[model.classes.index(word)] = self.weight * (own - float(model.centroids[k] @ h))
        return z

    def similarity(self, word: str, embedding: np.ndarray) -> float | None:
        """The cosine between an utterance's embedding and the mean direction of the speaker's
        enrolled clips of ``word``; None when the speaker enrolled no clip of it."""
        if self.sums is None or word not in self.words or not self.counts[self.words.index(word)]:
            return None
        return float(_unit(self.sums[self.words.index(word)]) @ _unit(embedding))

    def arrays(self) -> dict[str, np.ndarray]:
        """The examples as arrays, for a speaker profile."""
        sums = self.sums if self.sums is not None else np.zeros((len(self.words), 0))
        return {
            "keyword_words": np.array(self.words),
            "keyword_sums": sums,
            "keyword_counts": self.counts.copy(),
        }

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        """Take the examples of a speaker profile (the arrays of :meth:`arrays`)."""
        words = tuple(str(w) for w in arrays["keyword_words"])
        sums, counts = np.asarray(arrays["keyword_sums"]), np.asarray(arrays["keyword_counts"])
        self.sums = np.zeros((len(self.words), sums.shape[1])) if sums.size else None
        self.counts = np.zeros(len(self.words))
        for j, word in enumerate(words):
            if word in self.words and self.sums is not None:
                self.sums[self.words.index(word)] = sums[j]
                self.counts[self.words.index(word)] = counts[j]


def load_model(path: str | Path = WEIGHTS) -> KeywordModel | None:
    """The classifier saved at ``path``; None when there is no such file."""
    path = Path(path)
    if not path.is_file():
        return None
    with np.load(path) as z:
        n = sum(1 for k in z.files if k.startswith("conv") and k.endswith("_w"))
        return KeywordModel(
            classes=tuple(str(c) for c in z["classes"]),
            convs=tuple((z[f"conv{k}_w"], z[f"conv{k}_b"]) for k in range(n)),
            head=(z["head_w"], z["head_b"]),
            centroids=z["centroids"].astype(np.float64) if "centroids" in z.files else None,
            pretrained=(
                PretrainedHead(
                    conv=(z["pre_conv_w"], z["pre_conv_b"]),
                    head=(z["pre_head_w"], z["pre_head_b"]),
                    mean=z["pre_mean"],
                    std=z["pre_std"],
                    mix=round(float(z["pre_mix"]), 6),  # stored as float32
                )
                if "pre_mix" in z.files
                else None
            ),
        )
