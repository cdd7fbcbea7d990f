"""Speaker adaptation: fit the acoustic model to the person speaking, without labels.

A teaching session has one teacher, who says the same few phrases again and again. The
recognizer aligns each utterance it accepted against the phrase it heard and collects, per
Gaussian of the model, how much of that person's speech it explains and where that speech lies.
From these statistics it fits

1. a maximum-likelihood linear regression (MLLR) of all the means: one affine transform per
   feature stream, ``mean' = A mean + b``, pulled toward the identity while there is little
   speech, which moves every Gaussian, also those the phrases never use; then
2. a maximum a posteriori (MAP) step: each Gaussian the speaker did use moves further, from its
   transformed mean toward the speaker's own data, as far as its share of the data allows.

The adapted means are written in sphinx's format and the decoders rebuilt on them
(pocketsphinx's ``-mean``). This happens after 10, 20 and 40 accepted utterances, then the
model is settled.

Nothing here needs sphinxtrain: the model's means, variances and mixture weights are read from
the files the pocketsphinx wheel ships, the features from the cepstra that pocketsphinx logs
(``mfclogdir``) with the model's own batch CMN and delta windows, and the state alignment from
pocketsphinx's aligner. ``transformed`` moves the means exactly as pocketsphinx's own ``-mllr``
does (``write_mllr``; ``tests/speech/test_adaptation.py`` checks both give the same scores).
Measured on the tuning voices as one session per voice (``docs/voice.md``): 94.0% of
utterances heard right without adaptation, 94.9% with MLLR alone, 96.8% with MLLR and MAP.
"""

from __future__ import annotations

import glob
import os
import struct
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.errors import UserError
from teachrl.speech.sphinx import run_utterance
from teachrl.storage.speakers import OPTIONAL_KEYS, load_speaker, save_speaker

#: pocketsphinx's mixture weights are 8-bit -log values in base 1.0001, shifted by 10 bits.
_MIXW_SCALE = 1024 * np.log(1.0001)
#: pocketsphinx's default variance floor (``-varfloor``).
_VAR_FLOOR = 1e-4
#: Gaussians with a smaller posterior than this add nothing worth the arithmetic.
_MIN_POSTERIOR = 1e-4


@dataclass(frozen=True)
class AdaptationConfig:
    """When and how strongly the recognizer adapts to its speaker."""

    first_after: int = 10
    """Accepted utterances before the first transform."""
    growth: float = 2.0
    """Each later transform waits until the accepted utterances have grown by this factor
    (10, 20, 40, ...): early transforms improve fast, and rebuilding the decoders costs about
    0.3 s, so it happens ever more rarely."""
    prior: float = 20.0
    """Weight of the identity transform in the MLLR regression (in units of the statistics' own
    weight, about 60 frames of speech per unit): the transform starts near the identity and
    follows the speaker as speech accumulates. Tuning voices: 20 and 60 alike."""
    map_weight: float | None = 5.0
    """MAP step on top of the transform: each Gaussian moves from its transformed mean toward
    the speaker's own observations once it has seen more than this many frames (its occupancy).
    None: the MLLR transform alone. Tuning voices, as sessions: MLLR alone 94.9% best phrase;
    with MAP at 100, 20, 10, 5, 2 frames 95.7, 96.6, 96.5, 96.8, 96.4%."""
    last_after: int = 40
    """No transform after this many accepted utterances: by then it has settled, and the
    utterances that follow cost nothing extra to decode."""
    min_confidence: float | None = None
    """Utterances used for adaptation must be at least this confident; None takes the
    recognizer's acceptance threshold."""
    profile: Path | None = None
    """A speaker profile file (``storage.speakers``): read at start when it exists, so a
    returning teacher is heard with their adapted model from the first word, and written after
    every refit."""

    def __post_init__(self) -> None:
        if self.first_after < 1:
            raise ValueError("first_after must be at least 1")
        if self.growth <= 1.0:
            raise ValueError("growth must be above 1")
        if self.last_after < self.first_after:
            raise ValueError("last_after must be at least first_after")
        if self.prior < 0:
            raise ValueError("prior must be >= 0")
        if self.map_weight is not None and self.map_weight <= 0:
            raise ValueError("map_weight must be positive (or None)")


def _read_gaussians(path: Path) -> np.ndarray:
    """A sphinx ``means`` or ``variances`` file -> array [codebook, stream, density, dim]."""
    data = path.read_bytes()
    at = data.index(b"endhdr\n") + 7
    magic = struct.unpack("<I", data[at : at + 4])[0]
    order = "<" if magic == 0x11223344 else ">"
    at += 4
    n_cb, n_feat, n_density = struct.unpack(order + "3i", data[at : at + 12])
    at += 12
    lengths = struct.unpack(order + f"{n_feat}i", data[at : at + 4 * n_feat])
    at += 4 * n_feat + 4  # the lengths, then the total count
    if len(set(lengths)) != 1:
        raise ValueError(f"{path}: streams of unequal length are not supported")
    values = np.frombuffer(
        data, dtype=order + "f4", count=n_cb * n_feat * n_density * lengths[0], offset=at
    )
    return values.astype(np.float64).reshape(n_cb, n_feat, n_density, lengths[0])


def _read_mixture_weights(path: Path, n_feat: int) -> np.ndarray:
    """A ``sendump`` file -> log mixture weights [stream, density, senone]."""
    data = path.read_bytes()
    at = 0

    def int32() -> int:
        nonlocal at
        value = int(struct.unpack("<i", data[at : at + 4])[0])
        at += 4
        return value

    for _ in range(2):  # the title and the header
        n = int32()
        at += n
    while (n := int32()) != 0:
        text = data[at : at + n]
        if text.startswith(b"cluster_count ") and int(text.split()[1].rstrip(b"\0")) != 0:
            raise ValueError(f"{path}: clustered mixture weights are not supported")
        at += n
    rows, cols = int32(), int32()
    raw = np.frombuffer(data, dtype=np.uint8, count=n_feat * rows * cols, offset=at)
    return -raw.astype(np.float64).reshape(n_feat, rows, cols) * _MIXW_SCALE


def _read_ciphones(path: Path) -> list[str]:
    """The context-independent phones of a binary ``mdef``, in codebook order."""
    data = path.read_bytes()
    if data[:4] != b"BMDF":
        raise ValueError(f"{path}: not a binary model definition")
    at = 12 + struct.unpack("<i", data[8:12])[0]
    n_ciphone = struct.unpack("<i", data[at : at + 4])[0]
    at += 40  # ten int32 counts
    names = data[at:].split(b"\0", n_ciphone)[:n_ciphone]
    return [n.decode() for n in names]


@dataclass(frozen=True)
class AcousticModel:
    """The parts of a pocketsphinx phonetically-tied-mixture model that MLLR needs."""

    means: np.ndarray
    """[codebook, stream, density, dim]; one codebook per context-independent phone."""
    variances: np.ndarray
    log_weights: np.ndarray
    """[stream, density, senone]."""
    ciphones: tuple[str, ...]

    @classmethod
    def load(cls, directory: str | Path) -> AcousticModel:
        """Read a model directory (``means``, ``variances``, ``sendump``, ``mdef``).

        Raises:
            ValueError: the model is not a PTM model with 1s_c_d_dd features and batch CMN,
                the only kind whose features this module reproduces.
        """
        d = Path(directory)
        params = (d / "feat.params").read_text().split()
        options = dict(zip(params[::2], params[1::2], strict=False))
        if options.get("-feat") != "1s_c_d_dd" or options.get("-cmn", "batch") != "batch":
            raise ValueError(f"{d}: speaker adaptation needs 1s_c_d_dd features with batch CMN")
        means = _read_gaussians(d / "means")
        variances = np.maximum(_read_gaussians(d / "variances"), _VAR_FLOOR)
        weights = _read_mixture_weights(d / "sendump", means.shape[1])
        ciphones = tuple(_read_ciphones(d / "mdef"))
        if len(ciphones) != means.shape[0]:
            raise ValueError(f"{d}: not a phonetically tied mixture model")
        return cls(means, variances, weights, ciphones)

    def transformed(self, transform: Sequence[tuple[np.ndarray, np.ndarray]]) -> AcousticModel:
        """The model with every mean moved by a per-stream (A, b), as pocketsphinx applies it."""
        means = np.stack([self.means[:, f] @ a.T + b for f, (a, b) in enumerate(transform)], axis=1)
        return AcousticModel(means, self.variances, self.log_weights, self.ciphones)

    def codebook_log_likelihoods(
        self, codebook: int, stream: int, obs: np.ndarray, senones: np.ndarray
    ) -> np.ndarray:
        """The weighted log-likelihood (up to a constant) of each observation [T, dim] under
        each Gaussian of one codebook in one stream, the weights those of each frame's senone:
        [T, K], as matrix products."""
        inv_var = 1.0 / self.variances[codebook, stream]  # [K, n]
        mu = self.means[codebook, stream]
        loglik = -0.5 * (
            (obs**2) @ inv_var.T
            - 2.0 * obs @ (mu * inv_var).T
            + ((mu**2) * inv_var + np.log(self.variances[codebook, stream])).sum(axis=1)
        )
        return loglik + self.log_weights[stream][:, senones].T

    def score(self, feats: np.ndarray, frames: Sequence[tuple[int, int, int]]) -> float:
        """The mean log-likelihood per aligned frame (up to a constant): higher fits better."""
        total = 0.0
        for c, f, obs, senones in _by_codebook(feats, frames, self.n_streams):
            loglik = self.codebook_log_likelihoods(c, f, obs, senones)
            top = loglik.max(axis=1)
            total += float(np.sum(top + np.log(np.exp(loglik - top[:, None]).sum(axis=1))))
        return total / max(len(frames), 1)

    @property
    def n_streams(self) -> int:
        return int(self.means.shape[1])

    @property
    def dim(self) -> int:
        return int(self.means.shape[3])


def _by_codebook(
    feats: np.ndarray, frames: Sequence[tuple[int, int, int]], n_streams: int
) -> Iterator[tuple[int, int, np.ndarray, np.ndarray]]:
    """The aligned frames grouped by codebook, per stream: (codebook, stream, observations
    [T, dim], senones [T])."""
    if not frames:
        return
    t, cb, sen = (np.asarray(v) for v in zip(*frames, strict=True))
    for c in np.unique(cb):
        mine = cb == c
        for f in range(n_streams):
            yield int(c), f, feats[f][t[mine]], sen[mine]


def read_cepstra(path: str | Path, dim: int = 13) -> np.ndarray:
    """A sphinx MFCC file (a big-endian count, then float32 cepstra) -> [frames, dim]."""
    data = Path(path).read_bytes()
    count = struct.unpack(">i", data[:4])[0]
    return (
        np.frombuffer(data, dtype=">f4", count=count, offset=4).astype(np.float64).reshape(-1, dim)
    )


def features(cepstra: np.ndarray) -> np.ndarray:
    """The model's 1s_c_d_dd streams from raw cepstra: [stream, frames, dim].

    Batch CMN, then sphinx's delta (c[t+2] - c[t-2]) and delta-delta ((c[t+3] - c[t+1]) -
    (c[t-1] - c[t-3])) windows, the edges padded with copies of the first and last frames.
    """
    c = cepstra - cepstra.mean(axis=0)
    padded = np.concatenate([np.repeat(c[:1], 3, 0), c, np.repeat(c[-1:], 3, 0)])
    t = np.arange(len(c)) + 3
    delta = padded[t + 2] - padded[t - 2]
    accel = (padded[t + 3] - padded[t + 1]) - (padded[t - 1] - padded[t - 3])
    return np.stack([c, delta, accel])


class SpeakerStatistics:
    """What adaptation needs of a speaker's aligned speech, for MLLR and MAP alike.

    Per stream, codebook and Gaussian: its occupancy (summed posteriors) and the
    posterior-weighted sum of the observations; the regression and the MAP means are formed from
    them only when asked for, so adding an utterance costs a few milliseconds."""

    def __init__(self, model: AcousticModel) -> None:
        self.model = model
        s, c, k, n = model.means.shape[1], model.means.shape[0], model.means.shape[2], model.dim
        self._occupancy = np.zeros((s, c, k))
        self._observed = np.zeros((s, c, k, n))
        self.frames = 0
        self.utterances = 0

    def add(self, feats: np.ndarray, frames: Sequence[tuple[int, int, int]]) -> None:
        """Add one aligned utterance: ``feats`` [stream, frames, dim] and, per aligned frame,
        (frame, codebook, senone)."""
        for c, f, obs, senones in _by_codebook(feats, frames, self.model.n_streams):
            loglik = self.model.codebook_log_likelihoods(c, f, obs, senones)
            post = np.exp(loglik - loglik.max(axis=1, keepdims=True))
            post /= post.sum(axis=1, keepdims=True)
            post[post < _MIN_POSTERIOR] = 0.0
            self._occupancy[f, c] += post.sum(axis=0)
            self._observed[f, c] += post.T @ obs
        self.frames += len(frames)
        self.utterances += 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The statistics as arrays, for a speaker profile."""
        return {
            "occupancy": self._occupancy,
            "observed": self._observed,
            "utterances": np.array(self.utterances),
            "frames": np.array(self.frames),
        }

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        """Take the statistics of a speaker profile.

        Raises:
            ValueError: the profile was made with another acoustic model.
        """
        if arrays["occupancy"].shape != self._occupancy.shape or (
            arrays["observed"].shape != self._observed.shape
        ):
            raise ValueError("the speaker profile was made with another acoustic model")
        self._occupancy = np.array(arrays["occupancy"], dtype=np.float64)
        self._observed = np.array(arrays["observed"], dtype=np.float64)
        self.utterances = int(arrays["utterances"])
        self.frames = int(arrays["frames"])

    def map_means(self, prior_means: np.ndarray, weight: float) -> np.ndarray:
        """Maximum a posteriori means: each Gaussian moves from ``prior_means`` (the model's
        means, or the MLLR-transformed ones) toward the speaker's observations as its occupancy
        grows past ``weight`` frames; Gaussians the speaker never used stay at the prior."""
        occ = np.moveaxis(self._occupancy, 0, 1)[..., None]  # [codebook, stream, K, 1]
        observed = np.moveaxis(self._observed, 0, 1)
        return (weight * prior_means + observed) / (weight + occ)

    def transform(self, prior: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per stream (A, b), each row solved with ``prior`` times the identity row added."""
        m, n = self.model, self.model.dim
        out = []
        for f in range(m.n_streams):
            mu = m.means[:, f].reshape(-1, n)  # every Gaussian of every codebook
            inv_var = 1.0 / m.variances[:, f].reshape(-1, n)
            xi = np.concatenate([np.ones((len(mu), 1)), mu], axis=1)  # [G, n+1]
            occ = self._occupancy[f].reshape(-1)
            g = np.einsum("gi,ga,gb->iab", occ[:, None] * inv_var, xi, xi, optimize=True)
            k = np.einsum("gi,ga->ia", self._observed[f].reshape(-1, n) * inv_var, xi)
            a, b = np.eye(n), np.zeros(n)
            for i in range(n):
                identity = np.zeros(n + 1)
                identity[1 + i] = 1.0
                w = np.linalg.solve(g[i] + prior * np.eye(n + 1), k[i] + prior * identity)
                b[i], a[i] = w[0], w[1:]
            out.append((a, b))
        return out


def write_means(means: np.ndarray, path: str | Path) -> Path:
    """Write means [codebook, stream, density, dim] in sphinx's binary format (no checksum)."""
    n_cb, n_feat, n_density, dim = means.shape
    body = struct.pack("<I3i", 0x11223344, n_cb, n_feat, n_density)
    body += struct.pack(f"<{n_feat}i", *([dim] * n_feat)) + struct.pack("<i", means.size)
    path = Path(path)
    path.write_bytes(b"s3\nversion 1.0\nendhdr\n" + body + means.astype("<f4").tobytes())
    return path


def write_mllr(transform: Iterable[tuple[np.ndarray, np.ndarray]], path: str | Path) -> Path:
    """Write a one-class transform in pocketsphinx's ``-mllr`` format (variances unscaled)."""
    streams = list(transform)
    lines = ["1", str(len(streams))]
    for a, b in streams:
        lines.append(str(len(b)))
        lines += [" ".join(f"{v:.7g}" for v in row) for row in a]
        lines.append(" ".join(f"{v:.7g}" for v in b))
        lines.append(" ".join("1" for _ in b))
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


class Aligner:
    """Aligns an utterance to a phrase state by state and returns its features.

    Args:
        ps: the pocketsphinx module.
        dictionary: a pronunciation dictionary file with every (accent variant of a) vocabulary
            word, so that variants align too.
        model: the acoustic model (for its phone names).
    """

    def __init__(self, ps: Any, dictionary: Path, model: AcousticModel) -> None:
        self._dir = tempfile.TemporaryDirectory(prefix="teachrl-adapt-")
        # bestpath off: the lattice rescoring after the word alignment pass sometimes loses the
        # final state, and the state alignment then fails (6 of 372 tuning utterances).
        self._decoder = ps.Decoder(
            samprate=16000,
            lm=None,
            loglevel="FATAL",
            dict=str(dictionary),
            mfclogdir=self._dir.name,
            bestpath=False,
        )
        self._codebook = {p: i for i, p in enumerate(model.ciphones)}

    def align(
        self, pcm: bytes, phrase: str
    ) -> tuple[np.ndarray, list[tuple[int, int, int]]] | None:
        """(features [stream, frames, dim], [(frame, codebook, senone)]) of 16 kHz PCM spoken as
        ``phrase``, or None where the aligner finds no path."""
        for old in glob.glob(os.path.join(self._dir.name, "*.mfc")):
            os.remove(old)  # each pass logs the same cepstra; keep only this utterance's
        try:
            self._decoder.set_align_text(phrase)
            run_utterance(self._decoder, pcm)  # word alignment
            self._decoder.set_alignment()
            run_utterance(self._decoder, pcm)  # state alignment within it
            alignment = self._decoder.get_alignment()
        except RuntimeError:
            return None
        logged = sorted(glob.glob(os.path.join(self._dir.name, "*.mfc")))
        if alignment is None or not logged:
            return None
        cepstra = read_cepstra(logged[-1])
        frames = [
            (t, self._codebook[phone.name], int(state.name))
            for word in alignment
            for phone in word
            for state in phone
            for t in range(state.start, min(state.start + state.duration, len(cepstra)))
        ]
        return features(cepstra), frames


class SpeakerAdapter:
    """Collects a speaker's accepted utterances and says when a new transform is due.

    Args:
        ps: the pocketsphinx module.
        pronunciations: the recognizer's (word, pronunciation) pairs.
        config: when and how strongly to adapt.
    """

    def __init__(
        self, ps: Any, pronunciations: Iterable[tuple[str, str]], config: AdaptationConfig
    ) -> None:
        self.config = config
        self.model = AcousticModel.load(ps.get_model_path("en-us/en-us"))
        self._dir = tempfile.TemporaryDirectory(prefix="teachrl-speaker-")
        self.dictionary = Path(self._dir.name) / "vocabulary.dict"
        """The vocabulary's words alone, for the aligner and the rebuilt decoders: loading the
        whole pronunciation dictionary (135,000 words) is most of a decoder's 0.1 s start."""
        self.dictionary.write_text("".join(f"{w} {p}\n" for w, p in pronunciations))
        self._aligner = Aligner(ps, self.dictionary, self.model)
        self.reset()

    def reset(self) -> None:
        """Forget the speaker (a new person is teaching); the profile file, if any, is kept
        until the next refit overwrites it."""
        self.statistics = SpeakerStatistics(self.model)
        self._next = self.config.first_after
        self.transforms = 0
        self.extra: dict[str, np.ndarray] = {}
        """Other arrays kept in the profile with the statistics (the keyword classifier's
        examples of the speaker, ``keywords.KeywordSpeaker``)."""

    def resume(self) -> Path | None:
        """Take the statistics of ``config.profile`` when the file exists; returns the adapted
        means file to build the decoders on, or None (no profile, or too little in it).

        Raises:
            UserError: the file is not a speaker profile, or is one for another model.
        """
        if self.config.profile is None or (arrays := load_speaker(self.config.profile)) is None:
            return None
        self.extra = {k: v for k, v in arrays.items() if k in OPTIONAL_KEYS}
        try:
            self.statistics.restore(arrays)
        except ValueError as exc:
            raise UserError(f"{self.config.profile}: {exc}") from None
        while self.statistics.utterances >= self._next and not self.settled:
            self._advance()
        if not self.transforms and self.statistics.utterances:
            self._advance()  # an enrolment's profile holds fewer than first_after utterances
        return self._write() if self.transforms else None

    def _advance(self) -> None:
        """Count a refit and schedule the next (the last one uses exactly ``last_after``)."""
        grown = max(self._next + 1, round(self._next * self.config.growth))
        last = self.config.last_after
        self._next = grown if self._next == last else min(grown, last)
        self.transforms += 1

    def _write(self) -> Path:
        """The adapted means, written for the decoders to load."""
        return write_means(self.means(), Path(self._dir.name) / f"means-{self.transforms}")

    @property
    def settled(self) -> bool:
        """Whether the last transform has been fitted (nothing more is learned)."""
        return self._next > self.config.last_after

    def observe(self, pcm: bytes, phrase: str) -> Path | None:
        """Add an accepted utterance; returns a new means file for the decoders when one is
        due (pocketsphinx's ``-mean``)."""
        if self.settled:
            return None
        aligned = self._aligner.align(pcm, phrase)
        if aligned is None:
            return None
        self.statistics.add(*aligned)
        if self.statistics.utterances < self._next:
            return None
        self._advance()
        if self.config.profile is not None:
            save_speaker(self.config.profile, {**self.statistics.arrays(), **self.extra})
        return self._write()

    def enroll(self, pcm: bytes, phrase: str) -> bool:
        """Add an utterance known to be ``phrase`` (enrolment: the teacher was prompted for
        it), whatever the recognizer would have heard; False where it could not be aligned.
        Nothing is refitted until :meth:`fit`."""
        aligned = self._aligner.align(pcm, phrase)
        if aligned is None:
            return False
        self.statistics.add(*aligned)
        return True

    def fit(self) -> Path | None:
        """Refit on everything observed (after an enrolment) and save the profile; the means
        file for the decoders, or None when nothing was observed. Unsupervised adaptation goes
        on from here on the usual schedule."""
        if not self.statistics.utterances:
            return None
        self._advance()
        while self.statistics.utterances >= self._next and not self.settled:
            self._advance()
        if self.config.profile is not None:
            save_speaker(self.config.profile, {**self.statistics.arrays(), **self.extra})
        return self._write()

    def means(self) -> np.ndarray:
        """The model's means adapted to what has been observed: the MLLR transform, then the
        MAP step (``config.map_weight``)."""
        adapted = self.model.transformed(self.statistics.transform(self.config.prior)).means
        if self.config.map_weight is None:
            return adapted
        return self.statistics.map_means(adapted, self.config.map_weight)
