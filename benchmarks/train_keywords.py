"""Train the keyword classifier (``speech.keywords``) on the real *tuning* speakers and
synthesized tuning voices; write ``src/teachrl/data/keywords.npz``.

Data (never a held-out speaker or voice):
- every clip of a tuning speaker of ``shared/speech-real`` (``speech.real``): the classifier's
  words (up, down, left, right, stop, forward, backward) as themselves, every other word as
  ``OTHER``; each clip also in 6 augmented copies drawn afresh every epoch (``augment_batch``:
  speed 0.88-1.12, a shift of up to 0.08 s, room reverberation, a 4 kHz low-pass as from an
  8 kHz microphone, another utterance underneath, white or pink noise at 5-30 dB SNR; then
  a vocal tract length perturbation, the frequency axis scaled by 0.9-1.1, ``warp_factors``;
  then SpecAugment-style masks, ``spec_mask``);
- espeak-ng voices on the tuning voices' base voices (``corpus.TUNING_VOICES``; none of the
  held-out accents, nor the held-out voices' variants m2, m7, f4) and flite's tuning voices
  (``corpus.FLITE_TUNING_VOICES``: awb, rms; never kal or slt) saying the words (34 voices,
  two speeds: "forward" and "backward" have few real clips), the vocabulary's other phrases and
  some 40 words outside it (18 voices, one speed), as ``OTHER``.

``--no-warp --no-flite --width 1`` trains the recipe shipped before the sixteenth stop.

Then the second head (``keywords.PretrainedHead``, since the twentieth stop): a convolution
across the pretrained speech embedding's windows (``speech.embedding``) of the same items,
each also in :data:`PRETRAINED_ROUNDS` rounds of augmented copies drawn once
(``pretrained_inputs``), trained for :data:`PRETRAINED_EPOCHS` epochs. ``--no-pretrained``
leaves it out (the recipe before); ``--head-only`` keeps the network of the existing files
(``--out``, or each fold's in ``--fold-dir``) and trains the second head alone.

A small CNN (four 3x3 convolutions of 18/36/48/72 channels with batch norm, max pooling, mean
and max pooled into a linear layer), AdamW for 30 epochs, seeded, on the CPU in one thread (so
the weights are the same on every run of the same torch); the model also keeps each word's
mean embedding direction over the real training clips (``with_centroids``, for enrolment). With
``--folds K`` it first trains K models, each without a K-th of the tuning speakers and
synthesized voices, and writes every tuning item's out-of-fold probabilities (``--oof FILE``:
what the recognizer's thresholds are chosen on).

    .venv/bin/python benchmarks/train_keywords.py                      # the shipped weights
    .venv/bin/python benchmarks/train_keywords.py --folds 3 --oof /tmp/kw_oof.json \
        --fold-dir /tmp/kw_folds   # and each fold's model, for calibrate_keywords.py
    .venv/bin/python benchmarks/train_keywords.py --folds 3 --only 1 2 --no-final ...  # some folds
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.speech.audio import MODEL_RATE, read_wav, resample, speech_bounds
from teachrl.speech.corpus import FLITE_TUNING_VOICES, synthesize
from teachrl.speech.keywords import (
    HOP,
    N_FFT,
    OTHER,
    WEIGHTS,
    WINDOW,
    KeywordModel,
    PretrainedHead,
    _mel_filters,
    centre_span,
    fold_of,
    load_model,
    span_around,
)
from teachrl.speech.real import default_root, load_real
from teachrl.storage.vocabulary import load_vocabulary

WORDS = ("up", "down", "left", "right", "stop", "forward", "backward")
BASES = ("en-us", "en-gb-x-rp", "en-gb-x-gbcwmd", "en-gb-x-gbclan")
VARIANTS = ("", "+m1", "+m3", "+m5", "+f2", "+f3", "+f5", "+klatt")
#: Words outside the vocabulary (none of bench_speech.py's), some close to the words.
OOV_WORDS = (
    "yes", "no", "go", "on", "off", "okay", "hello", "wait", "now", "so", "thanks", "what",
    "cat", "dog", "house", "table", "water", "hand", "turn", "move", "very", "like", "that",
    "open", "close", "top", "drop", "shop", "cup", "light", "bright", "town", "round", "lift",
    "laughed", "upward", "sound", "white", "step", "four", "three", "eight", "again", "there",
)  # fmt: skip
SEED = 14


def synth_items(vocabulary_phrases: list[str], flite: bool = True) -> list[dict[str, Any]]:
    """(audio at 16 kHz, label, voice) of every synthesized training utterance (``flite``: also
    flite's tuning voices, ``corpus.FLITE_TUNING_VOICES``)."""
    voices = [b + v for b in BASES for v in VARIANTS]
    extra = list(FLITE_TUNING_VOICES) if flite else []
    out = []
    texts = [(w, w, voices + extra, (140, 180)) for w in WORDS]
    others = [p for p in vocabulary_phrases if p not in WORDS] + list(OOV_WORDS)
    texts += [(t, OTHER, voices[::2] + extra, (160,)) for t in others]
    for text, label, vs, speeds in texts:
        for voice in vs:
            for speed in speeds:
                a = synthesize(text, voice, speed)
                x = resample(a.samples, a.rate, MODEL_RATE)
                out.append(
                    {"x": x, "label": label, "group": voice, "id": f"{voice}:{speed}:{text}",
                     "real": False}
                )  # fmt: skip
    return out


def real_items(root: Path) -> list[dict[str, Any]]:
    """Every tuning speaker's clip at 16 kHz with its label."""
    out = []
    for clip in load_real(root):
        if clip.split != "tuning":
            continue
        a = read_wav(clip.path)
        x = resample(a.samples, a.rate, MODEL_RATE)
        label = clip.text if clip.text in WORDS else OTHER
        out.append(
            {"x": x, "label": label, "group": clip.speaker, "id": str(clip.path), "real": True}
        )
    return out


#: Each real clip's inputs per epoch: itself and this many augmented copies, drawn afresh every
#: epoch (a synthesized utterance: itself and one copy).
AUGMENTED_COPIES = 6
#: Seconds of audio kept around each utterance's centre for augmenting (a slowed-down word
#: still fills the classifier's one second).
WIDE_SPAN = 1.5


def wide_span(x: np.ndarray) -> np.ndarray | None:
    """:data:`WIDE_SPAN` seconds centred on the speech as ``keywords.centre_span`` centres it
    (None: not an isolated word); its middle second is exactly ``centre_span(x)``."""
    if centre_span(x) is None:
        return None
    first, end = speech_bounds(x, MODEL_RATE, lead=0.0, trail=0.0, slack=0.0)
    return span_around(x, first, end, WIDE_SPAN)


def torch_log_mel(spans: Any, warp: Any = None) -> Any:
    """``keywords.log_mel`` of a batch of one-second spans (B, 16000), in torch; ``warp`` (B,),
    when given, scales each input's frequency axis by its factor (``warp_factors``)."""
    import torch

    x = torch.cat([spans[:, :1], spans[:, 1:] - 0.97 * spans[:, :-1]], dim=1)
    frames = x.unfold(1, WINDOW, HOP) * torch.tensor(np.hanning(WINDOW), dtype=torch.float32)
    spec = torch.fft.rfft(frames, N_FFT).abs() ** 2
    if warp is not None:
        # The power heard at bin f is the input's at f / warp (linear between bins): a factor
        # above 1 moves every formant up, as a shorter vocal tract does.
        src = (torch.arange(spec.shape[2])[None, :] / warp[:, None]).clamp(max=spec.shape[2] - 1)
        lo = src.floor().long().clamp(max=spec.shape[2] - 2)
        frac = (src - lo)[:, None, :]
        lo = lo[:, None, :].expand(-1, spec.shape[1], -1)
        spec = spec.gather(2, lo) * (1 - frac) + spec.gather(2, lo + 1) * frac
    mel = torch.tensor(_mel_filters(), dtype=torch.float32)
    feats = torch.log(spec @ mel.T + 1e-10).transpose(1, 2)  # (B, N_MELS, frames)
    top = feats.amax(dim=(1, 2), keepdim=True)
    feats = torch.maximum(feats, top - 18.0)
    mean = feats.mean(dim=(1, 2), keepdim=True)
    std = feats.std(dim=(1, 2), keepdim=True, unbiased=False)
    return (feats - mean) / (std + 1e-6)


def augment_batch(wide: Any, g: Any, out_n: int = MODEL_RATE) -> Any:
    """Augmented spans of ``out_n`` samples (one second by default) of a batch of wide spans:
    speed 0.88-1.12 (pitch and tempo together), a shift of up to 0.08 s, room reverberation
    (30%), a 4 kHz low-pass as from an 8 kHz microphone (20%), another utterance of the batch
    underneath at 10-25 dB below (20%), white or pink noise at 5-30 dB SNR (70%)."""
    import torch

    b, n = wide.shape
    u = lambda *shape: torch.rand(*shape, generator=g)  # noqa: E731
    rate = 0.88 + 0.24 * u(b, 1)
    shift = torch.floor((u(b, 1) * 2 - 1) * 1280)
    pos = n // 2 + (torch.arange(out_n)[None, :] - out_n // 2 + shift) * rate
    lo = torch.floor(pos).long().clamp(0, n - 2)
    frac = (pos - lo).clamp(0, 1)
    x = wide.gather(1, lo) * (1 - frac) + wide.gather(1, lo + 1) * frac
    x = torch.where((pos >= 0) & (pos <= n - 1), x, torch.zeros(()))

    def some(p: float) -> Any:  # which inputs of the batch get a step, each with probability p
        return torch.nonzero(u(b) < p)[:, 0]

    def level(y: Any) -> Any:  # the RMS of the louder half of the 10 ms frames
        energy = (y**2).reshape(len(y), out_n // HOP, HOP).mean(dim=2)
        top = torch.sort(energy, dim=1).values[:, energy.shape[1] // 2 :]
        return torch.sqrt(top.mean(dim=1, keepdim=True) + 1e-12)

    # Reverberation: the direct sound and an exponentially decaying noise tail, RT60 0.15-0.6 s.
    if len(k := some(0.3)):
        ir_n, m = 4800, out_n + 4800
        t = torch.arange(ir_n)[None, :] / MODEL_RATE
        decay = torch.exp(-6.9 * t / (0.15 + 0.45 * u(len(k), 1)))
        ir = 0.3 * torch.randn(len(k), ir_n, generator=g) * decay
        ir[:, 0] = 1.0
        x[k] = torch.fft.irfft(torch.fft.rfft(x[k], m) * torch.fft.rfft(ir, m), m)[:, :out_n]
    if len(k := some(0.2)):
        spec = torch.fft.rfft(x[k])
        spec[:, int(spec.shape[1] * 4000 / (MODEL_RATE / 2)) :] = 0
        x[k] = torch.fft.irfft(spec, out_n)
    if len(k := some(0.2)):
        other = torch.roll(x, 1, dims=0)[k]
        gain = level(x[k]) / (level(other) + 1e-9) * 10 ** (-(10 + 15 * u(len(k), 1)) / 20)
        x[k] = x[k] + other * gain
    if len(k := some(0.7)):
        noise = torch.randn(len(k), out_n, generator=g)
        if len(pink := torch.nonzero(u(len(k)) < 0.5)[:, 0]):
            tilt = torch.sqrt(torch.arange(out_n // 2 + 1).clamp(min=1))
            noise[pink] = torch.fft.irfft(torch.fft.rfft(noise[pink]) / tilt, out_n)
        snr = 5 + 25 * u(len(k), 1)
        noise = noise * level(x[k]) / (noise.pow(2).mean(dim=1, keepdim=True).sqrt() + 1e-12)
        x[k] = x[k] + noise * 10 ** (-snr / 20)
    return x


#: Vocal tract length perturbation (Jaitly & Hinton 2013): each augmented copy's frequency axis
#: scaled by a factor drawn uniformly from this range, independently of the speed's change of
#: pitch and tempo.
WARP = (0.9, 1.1)


def warp_factors(n: int, g: Any) -> Any:
    """:data:`WARP` factors for ``n`` inputs."""
    import torch

    lo, hi = WARP
    return lo + (hi - lo) * torch.rand(n, generator=g)


def spec_mask(feats: Any, g: Any) -> Any:
    """SpecAugment-style masks on a batch of inputs (B, N_MELS, frames): two bands of up to 6
    mel bands and two stretches of up to 10 frames set to the mean (0), each input 80% of the
    time."""
    import torch

    b, m, f = feats.shape
    keep = torch.ones_like(feats)
    for size, axis_len, dim in ((6, m, 1), (6, m, 1), (10, f, 2), (10, f, 2)):
        width = torch.floor(torch.rand(b, 1, generator=g) * (size + 1))
        start = torch.floor(torch.rand(b, 1, generator=g) * (axis_len - width + 1))
        idx = torch.arange(axis_len)[None, :]
        band = ((idx >= start) & (idx < start + width)).float()
        keep = keep * (1 - (band[:, :, None] if dim == 1 else band[:, None, :]))
    on = (torch.rand(b, 1, 1, generator=g) < 0.8).float()
    return feats * (1 - on) + feats * keep * on


#: The network's channels are (12, 24, 32, 48) x this: 1.5 since the sixteenth stop (chosen on
#: the three tuning folds, docs/voice.md).
WIDTH = 1.5


def build_net(n_classes: int, width: float = WIDTH) -> Any:
    """The network; ``width`` scales every layer's channels (12, 24, 32, 48 at 1)."""
    import torch
    from torch import nn

    def block(i: int, o: int, pool: bool) -> list[Any]:
        layers = [nn.Conv2d(i, o, 3, padding=1), nn.BatchNorm2d(o), nn.ReLU()]
        return [*layers, nn.MaxPool2d(2)] if pool else layers

    class Net(nn.Module):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            c = [round(n * width) for n in (12, 24, 32, 48)]
            self.body = nn.Sequential(
                *block(1, c[0], True), *block(c[0], c[1], True), *block(c[1], c[2], True),
                *block(c[2], c[3], False),
            )  # fmt: skip
            self.drop = nn.Dropout(0.25)
            self.head = nn.Linear(2 * c[3], n_classes)

        def forward(self, x: Any) -> Any:
            h = self.body(x)
            h = torch.cat([h.mean(dim=(2, 3)), h.amax(dim=(2, 3))], dim=1)
            return self.head(self.drop(h))

    return Net()


def with_centroids(model: KeywordModel, items: list[dict[str, Any]]) -> KeywordModel:
    """The model with, per word, the mean direction of its real training clips' embeddings
    (what ``keywords.KeywordSpeaker`` compares an enrolled speaker's examples against)."""
    rows = []
    for word in model.words:
        units = [
            h / (np.linalg.norm(h) + 1e-9)
            for it in items
            if it["real"] and it["label"] == word and (h := model.embed(it["x"])) is not None
        ]
        mean = np.mean(units, axis=0)
        rows.append(mean / (np.linalg.norm(mean) + 1e-9))
    return replace(model, centroids=np.stack(rows))


def prepare(items: list[dict[str, Any]], classes: tuple[str, ...]) -> dict[str, Any]:
    """The items' wide spans, labels and loss weights as tensors (real clips count 2x the
    synthesized; items that are not isolated words are left out)."""
    import torch

    kept = [(it, w) for it in items if (w := wide_span(it["x"])) is not None]
    wide = torch.tensor(np.stack([w for _, w in kept]))
    real = torch.tensor([it["real"] for it, _ in kept])
    lo = (wide.shape[1] - MODEL_RATE) // 2
    return {
        "wide": wide,
        "plain": torch_log_mel(wide[:, lo : lo + MODEL_RATE]),
        "y": torch.tensor([classes.index(it["label"]) for it, _ in kept]),
        "w": torch.where(real, 2.0, 1.0),
        "real": real,
    }


def epoch_inputs(prep: dict[str, Any], g: Any, warp: bool = True) -> tuple[Any, Any, Any]:
    """One epoch's inputs: every item as it is, and fresh augmented copies (with masks, and
    with ``warp`` a vocal tract length perturbation) of each, :data:`AUGMENTED_COPIES` of a real
    clip and one of a synthesized utterance."""
    import torch

    copies = torch.where(prep["real"], AUGMENTED_COPIES, 1)
    idx = torch.repeat_interleave(torch.arange(len(copies)), copies)
    feats = [prep["plain"]]
    for i in range(0, len(idx), 512):
        spans = augment_batch(prep["wide"][idx[i : i + 512]], g)
        factors = warp_factors(len(spans), g) if warp else None
        feats.append(spec_mask(torch_log_mel(spans, factors), g))
    every = torch.cat([torch.arange(len(copies)), idx])
    return torch.cat(feats)[:, None], prep["y"][every], prep["w"][every]


@dataclass(frozen=True)
class Recipe:
    """How the classifier is trained beyond its data's real clips: the switches of the command
    line (all on, at :data:`WIDTH`, is the shipped recipe; ``Recipe(False, False, 1.0)`` the one
    shipped before the sixteenth stop)."""

    warp: bool = True
    """Vocal tract length perturbation of the augmented copies (``warp_factors``)."""
    flite: bool = True
    """flite's tuning voices among the synthesized utterances (``synth_items``)."""
    width: float = WIDTH
    """The network's channels, x this (``build_net``)."""


def train(
    prep: dict[str, Any], n_classes: int, epochs: int, seed: int, recipe: Recipe = Recipe()
) -> Any:
    import torch
    from torch import nn

    torch.manual_seed(seed)
    net = build_net(n_classes, recipe.width)
    g = torch.Generator().manual_seed(seed)
    n = len(prep["y"]) + int(torch.where(prep["real"], AUGMENTED_COPIES, 1).sum())
    opt = torch.optim.AdamW(net.parameters(), lr=3e-3, weight_decay=1e-3)
    steps = epochs * ((n + 63) // 64)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=3e-3, total_steps=steps)
    loss_fn = nn.CrossEntropyLoss(reduction="none", label_smoothing=0.05)
    for _ in range(epochs):
        x, y, w = epoch_inputs(prep, g, recipe.warp)
        net.train()
        order = torch.randperm(n, generator=g)
        for i in range(0, n, 64):
            b = order[i : i + 64]
            loss = (loss_fn(net(x[b]), y[b]) * w[b]).sum() / w[b].sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    net.eval()
    return net


#: The second head (``keywords.PretrainedHead``): its convolution's channels, its epochs, and
#: how many rounds of augmented copies of every item its inputs hold (the pretrained embedding
#: costs too much to draw fresh copies every epoch, so they are drawn once).
PRETRAINED_HIDDEN = 64
PRETRAINED_EPOCHS = 40
PRETRAINED_ROUNDS = 4
#: Seconds of audio kept around each utterance's centre for augmenting the second head's
#: ``embedding.SPAN`` seconds.
PRETRAINED_WIDE = 2.0
#: The weight of the second head's probabilities in the classifier's (chosen on the tuning
#: folds: docs/voice.md).
PRETRAINED_MIX = 0.6


def pretrained_inputs(items: list[dict[str, Any]], seed: int, folds: int = 0) -> dict[str, Any]:
    """The pretrained embedding's windows of every item (``keywords.centre_span``) and of
    :data:`PRETRAINED_ROUNDS` rounds of augmented copies (``augment_batch``;
    :data:`AUGMENTED_COPIES` of a real clip a round, one of a synthesized utterance), with
    each input's item; items that are not isolated words are left out. The copies are drawn in
    shuffled batches of one cross-validation fold at a time (``folds``; 0: all items as one),
    so the utterance that ``augment_batch`` lays underneath is another item of the same fold,
    never one that the fold's model must not hear."""
    import torch

    from teachrl.speech.embedding import SPAN, load_embedding, missing_reason

    net = load_embedding()
    if net is None:
        raise SystemExit(f"error: the pretrained speech embedding cannot run: {missing_reason()}")
    kept, plain, wide = [], [], []
    for i, it in enumerate(items):
        if (span := centre_span(it["x"], SPAN)) is None:
            continue
        first, end = speech_bounds(it["x"], MODEL_RATE, lead=0.0, trail=0.0, slack=0.0)
        kept.append(i)
        plain.append(span)
        wide.append(span_around(it["x"], first, end, PRETRAINED_WIDE))

    def embed(spans: list[np.ndarray] | np.ndarray) -> np.ndarray:
        batches = range(0, len(spans), 64)
        return np.concatenate([net.windows(np.stack(spans[i : i + 64])) for i in batches])

    real = np.array([items[i]["real"] for i in kept])
    fold = np.array([fold_of(items[i]["group"], folds) if folds else 0 for i in kept])
    copies = np.repeat(np.arange(len(kept)), np.where(real, AUGMENTED_COPIES, 1))
    g = torch.Generator().manual_seed(seed)
    wide_t = torch.tensor(np.stack(wide))
    x, src = [embed(plain)], [np.arange(len(kept))]
    for _ in range(PRETRAINED_ROUNDS):
        for k in np.unique(fold):
            mine = copies[fold[copies] == k]
            mine = mine[torch.randperm(len(mine), generator=g).numpy()]
            for i in range(0, len(mine), 256):
                spans = augment_batch(wide_t[mine[i : i + 256]], g, round(SPAN * MODEL_RATE))
                x.append(embed(spans.numpy()))
            src.append(mine)
    return {"x": np.concatenate(x), "item": np.array(kept)[np.concatenate(src)]}


def build_pretrained_net(dim: int, n_classes: int) -> Any:
    """The second head in torch: inputs (B, windows, ``dim``), standardized."""
    import torch
    from torch import nn

    class PretrainedNet(nn.Module):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            self.drop_in, self.drop_out = nn.Dropout(0.2), nn.Dropout(0.3)
            self.conv = nn.Conv1d(dim, PRETRAINED_HIDDEN, 3, padding=1)
            self.out = nn.Linear(2 * PRETRAINED_HIDDEN, n_classes)

        def forward(self, v: Any) -> Any:
            a = torch.relu(self.conv(self.drop_in(v.transpose(1, 2))))
            return self.out(self.drop_out(torch.cat([a.mean(dim=2), a.amax(dim=2)], dim=1)))

    return PretrainedNet()


def export_pretrained(net: Any, mean: np.ndarray, std: np.ndarray) -> PretrainedHead:
    """The numpy head (``keywords.PretrainedHead``) of a trained second head."""
    return PretrainedHead(
        conv=(net.conv.weight.detach().numpy(), net.conv.bias.detach().numpy()),
        head=(net.out.weight.detach().numpy(), net.out.bias.detach().numpy()),
        mean=mean.astype(np.float32),
        std=std.astype(np.float32),
        mix=PRETRAINED_MIX,
    )


def train_pretrained(
    inputs: dict[str, Any],
    items: list[dict[str, Any]],
    use: np.ndarray,
    classes: tuple[str, ...],
    seed: int,
) -> PretrainedHead:
    """The second head trained on the inputs of the items where ``use`` is True (real clips
    weigh 2x, as for the network)."""
    import torch
    from torch import nn

    keep = use[inputs["item"]]
    x, item = inputs["x"][keep], inputs["item"][keep]
    flat = x.reshape(-1, x.shape[-1])
    mean, std = flat.mean(axis=0), flat.std(axis=0) + 1e-6
    xt = torch.tensor((x - mean) / std, dtype=torch.float32)
    y = torch.tensor([classes.index(items[i]["label"]) for i in item])
    w = torch.tensor([2.0 if items[i]["real"] else 1.0 for i in item])
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    net = build_pretrained_net(x.shape[-1], len(classes))
    opt = torch.optim.AdamW(net.parameters(), lr=2e-3, weight_decay=1e-2)
    n = len(xt)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=2e-3, total_steps=PRETRAINED_EPOCHS * ((n + 127) // 128)
    )
    loss_fn = nn.CrossEntropyLoss(reduction="none", label_smoothing=0.05)
    net.train()
    for _ in range(PRETRAINED_EPOCHS):
        order = torch.randperm(n, generator=g)
        for i in range(0, n, 128):
            b = order[i : i + 128]
            loss = (loss_fn(net(xt[b]), y[b]) * w[b]).sum() / w[b].sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    net.eval()
    return export_pretrained(net, mean, std)


def export(net: Any, classes: tuple[str, ...]) -> KeywordModel:
    """The numpy model of a trained net, batch norm folded into the convolutions."""
    from torch import nn

    mods = list(net.body)
    convs = []
    for k, m in enumerate(mods):
        if isinstance(m, nn.Conv2d):
            bn = mods[k + 1]
            scale = (bn.weight / (bn.running_var + bn.eps).sqrt()).detach().numpy()
            wt = m.weight.detach().numpy() * scale[:, None, None, None]
            shift = bn.bias.detach().numpy()
            b = (m.bias.detach().numpy() - bn.running_mean.numpy()) * scale + shift
            convs.append((wt.astype(np.float32), b.astype(np.float32)))
    head = (net.head.weight.detach().numpy(), net.head.bias.detach().numpy())
    return KeywordModel(classes, tuple(convs), head)


def main() -> None:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=WEIGHTS)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--folds", type=int, default=0)
    parser.add_argument("--oof", type=Path, default=None)
    parser.add_argument("--fold-dir", type=Path, default=None, help="save each fold's model")
    parser.add_argument("--no-final", action="store_true", help="only the folds")
    parser.add_argument("--only", type=int, nargs="*", default=None, help="train these folds")
    parser.add_argument(
        "--seed", type=int, default=SEED, help="training seed (an ensemble's members differ)"
    )
    parser.add_argument(
        "--no-warp", action="store_true", help="no vocal tract length perturbation (as before)"
    )
    parser.add_argument(
        "--no-flite", action="store_true", help="no flite voices in the training data (as before)"
    )
    parser.add_argument("--width", type=float, default=WIDTH, help="channels x this (1: as before)")
    parser.add_argument(
        "--no-pretrained",
        action="store_true",
        help="no second head over the pretrained speech embedding (as before)",
    )
    parser.add_argument(
        "--head-only",
        action="store_true",
        help="keep the network of the existing --out (and --fold-dir) files; train the second "
        "head alone",
    )
    args = parser.parse_args()
    if args.head_only and args.no_pretrained:
        raise SystemExit("error: --head-only trains the second head: drop --no-pretrained")
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    root = args.root or default_root()
    if root is None:
        raise SystemExit("error: no shared/speech-real found: pass --root DIR")
    t0 = time.perf_counter()
    recipe = Recipe(warp=not args.no_warp, flite=not args.no_flite, width=args.width)
    items = real_items(root) + synth_items(list(load_vocabulary().phrases), recipe.flite)
    classes = (*WORDS, OTHER)
    print(f"{len(items)} items ({time.perf_counter() - t0:.0f} s to read and synthesize)")
    if args.head_only and args.folds and args.fold_dir is None:
        raise SystemExit("error: --head-only with --folds needs --fold-dir (the folds' networks)")
    pre = None
    if not args.no_pretrained:
        t1 = time.perf_counter()
        pre = pretrained_inputs(items, args.seed, args.folds)
        print(f"{len(pre['x'])} inputs of the second head ({time.perf_counter() - t1:.0f} s)")

    def network(part: list[dict[str, Any]], seed: int, existing: Path | None) -> KeywordModel:
        if args.head_only:
            model = load_model(existing) if existing is not None else None
            if model is None:
                raise SystemExit(f"error: --head-only needs the network at {existing}")
            return model
        net = train(prepare(part, classes), len(classes), args.epochs, seed, recipe)
        return with_centroids(export(net, classes), part)

    def with_head(model: KeywordModel, use: np.ndarray, seed: int) -> KeywordModel:
        if pre is None:
            return replace(model, pretrained=None)
        return replace(model, pretrained=train_pretrained(pre, items, use, classes, seed))

    if args.folds:
        oof: dict[str, dict[str, float]] = {}
        for k in range(args.folds) if args.only is None else args.only:
            t1 = time.perf_counter()
            fold = [it for it in items if fold_of(it["group"], args.folds) == k]
            rest = [it for it in items if fold_of(it["group"], args.folds) != k]
            use = np.array([fold_of(it["group"], args.folds) != k for it in items])
            existing = args.fold_dir / f"fold{k}.npz" if args.fold_dir else None
            model = network(rest, args.seed + k, existing)
            model = with_head(model, use, args.seed + k)
            if args.fold_dir:
                args.fold_dir.mkdir(parents=True, exist_ok=True)
                model.save(args.fold_dir / f"fold{k}.npz")
            right = n = real_right = real_n = 0
            for it in fold:
                p = model.probabilities(it["x"])
                if p is None:
                    continue
                oof[it["id"]] = p
                hit = max(p, key=lambda c: p[c]) == it["label"]
                right, n = right + hit, n + 1
                real_right, real_n = real_right + hit * it["real"], real_n + it["real"]
            print(
                f"fold {k}: {right}/{n} top-1 right, real clips {real_right}/{real_n} "
                f"({time.perf_counter() - t1:.0f} s)"
            )
        if args.oof:
            args.oof.write_text(json.dumps(oof))
    if args.no_final:
        return
    t1 = time.perf_counter()
    model = network(items, args.seed, args.out)
    with_head(model, np.ones(len(items), bool), args.seed).save(args.out)
    print(f"{len(items)} items; trained in {time.perf_counter() - t1:.0f} s -> {args.out}")


if __name__ == "__main__":
    main()
