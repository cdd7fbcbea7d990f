"""Train the keyword classifier (``speech.keywords``) on the real *tuning* speakers and
synthesized tuning voices; write ``src/teachrl/data/keywords.npz``.

Data (never a held-out speaker or voice):
- every clip of a tuning speaker of ``shared/speech-real`` (``speech.real``): the classifier's
  words (up, down, left, right, stop, forward, backward) as themselves, every other word as
  ``OTHER``; each clip also in augmented copies (speed 0.88-1.12, a shift of up to 0.08 s,
  white or pink noise at 5-30 dB SNR, a 4 kHz low-pass as from an 8 kHz microphone);
- espeak-ng voices on the tuning voices' base voices (``corpus.TUNING_VOICES``; none of the
  held-out accents, nor the held-out voices' variants m2, m7, f4) saying the words (32 voices,
  two speeds: "forward" and "backward" have few real clips), the vocabulary's other phrases and
  some 40 words outside it (16 voices, one speed), as ``OTHER``.

A small CNN (four 3x3 convolutions with batch norm, max pooling, mean and max pooled into a
linear layer), Adam, seeded, on the CPU in one thread (so the weights are the same on every
run of the same torch). With ``--folds K`` it first trains K models, each without a K-th of the
tuning speakers and synthesized voices, and writes every tuning item's out-of-fold
probabilities (``--oof FILE``: what the recognizer's thresholds are chosen on).

    .venv/bin/python benchmarks/train_keywords.py                      # the shipped weights
    .venv/bin/python benchmarks/train_keywords.py --folds 3 --oof /tmp/kw_oof.json \
        --fold-dir /tmp/kw_folds   # and each fold's model, for calibrate_keywords.py
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.speech.audio import MODEL_RATE, read_wav, resample
from teachrl.speech.corpus import synthesize
from teachrl.speech.keywords import OTHER, WEIGHTS, KeywordModel, centre_span, log_mel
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
AUGMENTED_COPIES = 6
SEED = 14


def _voice_key(voice: str) -> int:
    return hashlib.sha256(voice.encode()).digest()[0]


def synth_items(vocabulary_phrases: list[str]) -> list[dict[str, Any]]:
    """(audio at 16 kHz, label, voice) of every synthesized training utterance."""
    voices = [b + v for b in BASES for v in VARIANTS]
    out = []
    texts = [(w, w, voices, (140, 180)) for w in WORDS]
    others = [p for p in vocabulary_phrases if p not in WORDS] + list(OOV_WORDS)
    texts += [(t, OTHER, voices[::2], (160,)) for t in others]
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


def augment(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One augmented copy of a 16 kHz utterance (speed, noise, low-pass)."""
    r = rng.uniform(0.88, 1.12)
    n = max(int(len(x) / r), 16)
    x = np.interp(np.linspace(0, len(x) - 1, n), np.arange(len(x)), x).astype(np.float32)
    if rng.random() < 0.2:
        spec = np.fft.rfft(x)
        spec[int(len(spec) * 4000 / (MODEL_RATE / 2)) :] = 0
        x = np.fft.irfft(spec, len(x)).astype(np.float32)
    if rng.random() < 0.7:
        level = np.sqrt(np.mean(np.sort(x**2)[len(x) // 2 :]) + 1e-12)
        snr = rng.uniform(5.0, 30.0)
        noise = rng.normal(0.0, 1.0, len(x))
        if rng.random() < 0.5:  # pink: 1/f power
            spec = np.fft.rfft(noise)
            spec /= np.sqrt(np.maximum(np.arange(len(spec)), 1))
            noise = np.fft.irfft(spec, len(x))
        noise *= level / (np.sqrt(np.mean(noise**2)) + 1e-12) * 10 ** (-snr / 20)
        x = (x + noise).astype(np.float32)
    return x


def features(x: np.ndarray, rng: np.random.Generator | None) -> np.ndarray | None:
    """The classifier's input for one utterance (None: not an isolated word); with ``rng``, an
    augmented copy shifted by up to 0.08 s."""
    if rng is not None:
        x = augment(x, rng)
    span = centre_span(x)
    if span is None:
        return None
    if rng is not None:
        span = np.roll(span, int(rng.integers(-1280, 1281)))
    return log_mel(span)


def build_net(n_classes: int) -> Any:
    import torch
    from torch import nn

    def block(i: int, o: int, pool: bool) -> list[Any]:
        layers = [nn.Conv2d(i, o, 3, padding=1), nn.BatchNorm2d(o), nn.ReLU()]
        return [*layers, nn.MaxPool2d(2)] if pool else layers

    class Net(nn.Module):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            self.body = nn.Sequential(
                *block(1, 12, True), *block(12, 24, True), *block(24, 32, True),
                *block(32, 48, False),
            )  # fmt: skip
            self.drop = nn.Dropout(0.25)
            self.head = nn.Linear(96, n_classes)

        def forward(self, x: Any) -> Any:
            h = self.body(x)
            h = torch.cat([h.mean(dim=(2, 3)), h.amax(dim=(2, 3))], dim=1)
            return self.head(self.drop(h))

    return Net()


def train(data: list[tuple[np.ndarray, int, float]], n_classes: int, epochs: int, seed: int) -> Any:
    import torch
    from torch import nn

    torch.manual_seed(seed)
    net = build_net(n_classes)
    x = torch.tensor(np.stack([d[0] for d in data]))[:, None]
    y = torch.tensor([d[1] for d in data])
    w = torch.tensor([d[2] for d in data], dtype=torch.float32)
    opt = torch.optim.AdamW(net.parameters(), lr=3e-3, weight_decay=1e-3)
    steps = epochs * ((len(data) + 63) // 64)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=3e-3, total_steps=steps)
    loss_fn = nn.CrossEntropyLoss(reduction="none", label_smoothing=0.05)
    g = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        net.train()
        order = torch.randperm(len(data), generator=g)
        for i in range(0, len(data), 64):
            b = order[i : i + 64]
            loss = (loss_fn(net(x[b]), y[b]) * w[b]).sum() / w[b].sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    net.eval()
    return net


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


def dataset(
    items: list[dict[str, Any]], classes: tuple[str, ...], rng: np.random.Generator
) -> list[tuple[np.ndarray, int, float]]:
    """Features of the items and their augmented copies (real clips 2x the synthesized)."""
    out = []
    for it in items:
        weight = 2.0 if it["real"] else 1.0
        copies = AUGMENTED_COPIES if it["real"] else 1
        for c in range(copies + 1):
            f = features(it["x"], rng if c else None)
            if f is not None:
                out.append((f, classes.index(it["label"]), weight))
    return out


def main() -> None:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=WEIGHTS)
    parser.add_argument("--epochs", type=int, default=24)
    parser.add_argument("--folds", type=int, default=0)
    parser.add_argument("--oof", type=Path, default=None)
    parser.add_argument("--fold-dir", type=Path, default=None, help="save each fold's model")
    parser.add_argument("--no-final", action="store_true", help="only the folds")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    root = args.root or default_root()
    if root is None:
        raise SystemExit("error: no shared/speech-real found: pass --root DIR")
    t0 = time.perf_counter()
    items = real_items(root) + synth_items(list(load_vocabulary().phrases))
    classes = (*WORDS, OTHER)
    print(f"{len(items)} items ({time.perf_counter() - t0:.0f} s to read and synthesize)")
    if args.folds:
        oof: dict[str, dict[str, float]] = {}
        for k in range(args.folds):
            t1 = time.perf_counter()
            fold = [it for it in items if _voice_key(it["group"]) % args.folds == k]
            rest = [it for it in items if _voice_key(it["group"]) % args.folds != k]
            net = train(dataset(rest, classes, np.random.default_rng(SEED + k)), len(classes),
                        args.epochs, SEED + k)  # fmt: skip
            model = export(net, classes)
            if args.fold_dir:
                args.fold_dir.mkdir(parents=True, exist_ok=True)
                model.save(args.fold_dir / f"fold{k}.npz")
            right = n = 0
            for it in fold:
                p = model.probabilities(it["x"])
                if p is None:
                    continue
                oof[it["id"]] = p
                right += max(p, key=lambda c: p[c]) == it["label"]
                n += 1
            print(f"fold {k}: {right}/{n} top-1 right ({time.perf_counter() - t1:.0f} s)")
        if args.oof:
            args.oof.write_text(json.dumps(oof))
    if args.no_final:
        return
    t1 = time.perf_counter()
    data = dataset(items, classes, np.random.default_rng(SEED))
    net = train(data, len(classes), args.epochs, SEED)
    export(net, classes).save(args.out)
    print(f"{len(data)} training inputs; trained in {time.perf_counter() - t1:.0f} s -> {args.out}")


if __name__ == "__main__":
    main()
