"""Training CVM-Net-I on a dataset's training pairs, deterministic on the CPU,
within an epoch and time budget, resumable, validation recall every epoch."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ..errors import CvgraphError
from ..io import atomic_file, write_json
from .batches import SAME_HEADING_DEG, BatchDraw
from .loss import soft_margin_triplet
from .model import PRESETS, CVMNet
from .pairs import Pairs
from .recall import ranks_of_true_pairs, recall_at

logger = logging.getLogger("cvgraph")
MEAN, STD = 0.45, 0.25


def to_tensor(images: np.ndarray) -> torch.Tensor:
    """uint8 ``(N, H, W, 3)`` → normalised float ``(N, 3, H, W)``."""
    x = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float()
    return (x / 255.0 - MEAN) / STD


@torch.no_grad()
def embed(
    model: CVMNet, images: np.ndarray, branch: str, batch: int = 256
) -> np.ndarray:
    """Descriptors ``(N, D)`` float32 of ``images`` through ``branch``."""
    model.eval()
    fn = model.embed_ground if branch == "ground" else model.embed_aerial
    out = [fn(to_tensor(images[s : s + batch])) for s in range(0, len(images), batch)]
    return torch.cat(out).numpy().astype(np.float32)


# Images read and embedded at a time: a multiple of embed's batch, so that the
# descriptors are the very ones one whole call would give.
EMBED_CHUNK = 2048


def embed_in_chunks(
    model: CVMNet,
    n: int,
    read: Callable[[np.ndarray], np.ndarray],
    branch: str,
    allocate: Callable[[tuple[int, int]], np.ndarray] | None = None,
    chunk: int | None = None,
) -> np.ndarray:
    """Descriptors of ``n`` images that ``read(rows)`` returns a chunk at a
    time, so that memory holds one chunk of images, never all of them; into
    ``allocate((n, D))`` (a memory map, say) or a new float32 array."""
    out, chunk = None, chunk or EMBED_CHUNK
    for start in range(0, n, chunk):
        rows = np.arange(start, min(n, start + chunk))
        part = embed(model, read(rows), branch)
        if out is None:
            out = (allocate or (lambda shape: np.empty(shape, np.float32)))(
                (n, part.shape[1])
            )
        out[start : start + len(part)] = part
    if out is None:
        raise CvgraphError(f"embed: no {branch} images to embed")
    return out


def validation_recall(model: CVMNet, pairs: Pairs) -> dict:
    g = embed(model, pairs.ground, "ground")
    a = embed(model, pairs.aerial, "aerial")
    ranks = ranks_of_true_pairs(g, a, np.arange(len(a)))
    return {
        "recall_top1pct": recall_at(ranks, len(a), 1.0),
        "recall_top10pct": recall_at(ranks, len(a), 10.0),
    }


def _augment(
    g: torch.Tensor,
    a: torch.Tensor,
    gen: torch.Generator,
    dihedral: bool,
    photometric: float = 0.0,
):
    """Honest augmentation: mirror both views together; shift the aerial view by
    up to 3 px; with a panorama and a top-down view, also rotate by 90° steps;
    with ``photometric`` > 0, change each image's gain and offset on its own
    (cameras and hours differ between a ground and an aerial capture)."""
    b = g.shape[0]
    if photometric > 0:
        g, a = (_photometric(x, gen, photometric) for x in (g, a))
    flip = torch.rand(b, generator=gen) < 0.5
    g = torch.where(flip[:, None, None, None], g.flip(3), g)
    a = torch.where(flip[:, None, None, None], a.flip(3), a)
    if dihedral:
        k = int(torch.randint(4, (1,), generator=gen))
        a = torch.rot90(a, k, dims=(2, 3))
        g = torch.roll(g, shifts=-k * g.shape[3] // 4, dims=3)
    pad = 3
    ap = F.pad(a, (pad, pad, pad, pad), mode="replicate")
    dx, dy = (int(v) for v in torch.randint(0, 2 * pad + 1, (2,), generator=gen))
    a = ap[:, :, dy : dy + a.shape[2], dx : dx + a.shape[3]]
    return g, a


def _photometric(x: torch.Tensor, gen: torch.Generator, amount: float) -> torch.Tensor:
    """Per image and channel gain 1 ± ``amount`` and offset ± ``amount`` (in the
    normalised units of ``to_tensor``), the same for every pixel."""
    shape = (x.shape[0], x.shape[1], 1, 1)
    gain = 1 + amount * (2 * torch.rand(shape, generator=gen) - 1)
    offset = amount * (2 * torch.rand(shape, generator=gen) - 1)
    return x * gain + offset


def _kmeans_init(model: CVMNet, pairs: Pairs, seed: int) -> None:
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(pairs), size=min(256, len(pairs)), replace=False)
    with torch.no_grad():
        model.eval()
        for branch, vlad, imgs in (
            (model.ground, model.ground_vlad, pairs.ground),
            (model.aerial, model.aerial_vlad, pairs.aerial),
        ):
            f = branch(to_tensor(imgs[pick]))
            f = f.permute(0, 2, 3, 1).reshape(-1, f.shape[1]).numpy()
            f = f[rng.choice(len(f), size=min(20000, len(f)), replace=False)]
            vlad.init_centroids(f, seed)


def run_hash(cfg, data_key: str) -> str:
    """Identity of a trained model: every setting that decides its weights,
    the network's shape included (the time budget does not: it can only fail
    a run, never shorten one; nor does ``shipped``, which only says whether a
    shipped network may stand in for training)."""
    settings = dataclasses.asdict(cfg)
    settings.pop("time_budget_s")
    settings.pop("shipped")
    if settings["positive_radius"] == 0:  # off: the keys of models made before it
        settings.pop("positive_radius")
    for key, off in (
        ("positive_weight", "uniform"),
        ("street_negatives", 0.0),
        ("mined_negatives", 0.0),
    ):
        if settings[key] == off:  # the keys of models made before it
            settings.pop(key)
    if settings.get("positive_radius"):
        settings["positive_heading_deg"] = SAME_HEADING_DEG
    if settings["other_cities"]:  # since stop 49 each city in a frame apart
        settings["cities_apart"] = True
    shape = PRESETS[cfg.preset].as_dict() if cfg.preset in PRESETS else None
    blob = json.dumps(
        {"train": settings, "network": shape, "data": data_key}, sort_keys=True
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def train(
    pairs: Pairs,
    val: Pairs | None,
    cfg,
    out_dir: Path,
    panorama: bool = False,
    top_down: bool = False,
    progress: bool = True,
) -> dict:
    """Train and save ``model.safetensors`` + ``model.json`` in ``out_dir``; a
    ``checkpoint.pt`` there from an interrupted run of the same config resumes.

    Every epoch is trained: when ``cfg.time_budget_s`` (per call) runs out
    first, the call fails and leaves only the checkpoint, so that no shorter
    model is ever taken for the finished one."""
    if cfg.preset not in PRESETS:
        raise CvgraphError(f"train.preset: unknown '{cfg.preset}'")
    if len(pairs) < cfg.batch_size:
        raise CvgraphError(f"train: {len(pairs)} pairs, fewer than a batch")
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = CVMNet(PRESETS[cfg.preset], panorama=panorama)
    steps_per_epoch = len(pairs) // cfg.batch_size
    opt = torch.optim.AdamW(
        model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay
    )
    total = cfg.epochs * steps_per_epoch
    if total >= 4:
        sched = torch.optim.lr_scheduler.OneCycleLR(
            opt, max_lr=cfg.lr, total_steps=total, pct_start=max(0.25, 2 / total)
        )
    else:  # too few steps for a warm-up and a decay
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda _: 1.0)
    gen = torch.Generator().manual_seed(cfg.seed)
    start_epoch, history, spent = 0, [], 0.0
    ckpt = out_dir / "checkpoint.pt"
    if ckpt.exists():
        state = torch.load(ckpt, weights_only=True)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        gen.set_state(state["generator"])
        start_epoch = int(state["epoch"]) + 1
        history = json.loads(state["history"])
        spent = float(state["spent"])
        logger.warning("train: resuming at epoch %d from %s", start_epoch + 1, ckpt)
    elif cfg.kmeans_init:
        _kmeans_init(model, pairs, cfg.seed)
    draw = BatchDraw(pairs, cfg)
    g_all, a_all = pairs.ground, pairs.aerial
    this_call = 0.0  # the budget is per call: a resumed run gets it afresh
    for epoch in range(start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        if draw.n_mined and epoch > 0:  # the first epoch's network knows nothing
            draw.mine(embed(model, g_all, "ground"), embed(model, a_all, "aerial"))
        model.train()
        order = torch.randperm(len(pairs), generator=gen).numpy()
        losses = []
        bar = tqdm(
            range(steps_per_epoch),
            desc=f"train epoch {epoch + 1}/{cfg.epochs}",
            disable=not progress or None,
            leave=False,
        )
        for s in bar:
            idx = order[s * cfg.batch_size : (s + 1) * cfg.batch_size]
            idx, aidx, same = draw(idx, gen)
            g, a = to_tensor(g_all[idx]), to_tensor(a_all[aidx])
            if cfg.augment:
                g, a = _augment(
                    g, a, gen, panorama and top_down, cfg.photometric_jitter
                )
            dg, da = model(g, a)
            loss = soft_margin_triplet(dg, da, cfg.alpha, same, cfg.hard_fraction)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            losses.append(loss.item())
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.3f}")
        spent += time.perf_counter() - t0
        record = {"epoch": epoch + 1, "loss": float(np.mean(losses)), "seconds": spent}
        if val is not None and len(val) > 1:
            record.update(validation_recall(model, val))
        history.append(record)
        logger.info("train: %s", record)
        state = {
            "model": model.state_dict(),
            "optimizer": opt.state_dict(),
            "scheduler": sched.state_dict(),
            "generator": gen.get_state(),
            "epoch": epoch,
            "history": json.dumps(history),
            "spent": spent,
        }
        with atomic_file(ckpt) as tmp:
            torch.save(state, tmp)
        this_call += time.perf_counter() - t0
        budget = cfg.time_budget_s
        if budget is not None and this_call >= budget and epoch + 1 < cfg.epochs:
            # The epoch count decides the model, never the machine's load: an
            # unfinished model is not saved as one; the checkpoint resumes it.
            raise CvgraphError(
                f"train: the time budget of {budget:.0f} s was spent after epoch "
                f"{epoch + 1} of {cfg.epochs}; no model was saved. Run the same "
                f"command again to resume from {ckpt}, or raise "
                "train.time_budget_s (null: no budget)"
            )
    save_weights(model.state_dict(), out_dir / "model.safetensors")
    meta = {
        "preset": PRESETS[cfg.preset].as_dict(),
        "panorama": panorama,
        "train": dataclasses.asdict(cfg),
        "history": history,
    }
    # model.json last: its presence is what marks a finished model.
    write_json(out_dir / "model.json", meta)
    ckpt.unlink(missing_ok=True)
    return meta


def save_weights(weights: dict[str, torch.Tensor], path: Path) -> None:
    """``weights`` as a safetensors file at ``path``, written atomically."""
    from safetensors.torch import save_file

    with atomic_file(path) as tmp:
        save_file({k: v.contiguous() for k, v in weights.items()}, str(tmp))


def load_model(out_dir: Path) -> CVMNet:
    """A trained model from ``model.safetensors`` + ``model.json``."""
    from safetensors.torch import load_file

    from .model import Preset

    meta_path = out_dir / "model.json"
    if not meta_path.is_file():
        raise CvgraphError(f"{out_dir}: no trained model (model.json) there")
    meta = json.loads(meta_path.read_text())
    preset = meta["preset"]
    preset = Preset(
        **{
            **preset,
            "ground_blocks": tuple(preset["ground_blocks"]),
            "aerial_blocks": tuple(preset["aerial_blocks"]),
        }
    )
    model = CVMNet(preset, panorama=meta.get("panorama", False))
    model.load_state_dict(load_file(str(out_dir / "model.safetensors")))
    model.eval()
    return model
