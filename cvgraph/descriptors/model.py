"""CVM-Net-I: two unshared branches (ground, aerial), each a VGG-style backbone
and its own NetVLAD, then one fully connected layer shared by both, then L2."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from .netvlad import NetVLAD


@dataclass(frozen=True)
class Preset:
    """A network shape. ``*_blocks`` list channels per conv layer, ``0`` for a
    2×2 max-pool."""

    name: str
    ground_blocks: tuple[int, ...]
    aerial_blocks: tuple[int, ...]
    clusters: int
    dim: int
    batch_norm: bool = True
    dropout: float = 0.0

    def as_dict(self) -> dict:
        return asdict(self)


# VGG16 conv1_1 … conv5_3 (pools after blocks 1–4), K = 64, D = 4096: the paper's.
_VGG16 = (64, 64, 0, 128, 128, 0, 256, 256, 256, 0, 512, 512, 512, 0, 512, 512, 512)
PRESETS = {
    "paper": Preset("paper", _VGG16, _VGG16, 64, 4096, batch_norm=False, dropout=0.2),
    # Sized for two CPU cores: 32×64 ground images keep 3 pools, 64×64 aerial 4.
    "cpu": Preset(
        "cpu",
        ground_blocks=(16, 0, 32, 0, 64, 0, 96, 128),
        aerial_blocks=(16, 0, 32, 0, 64, 0, 96, 0, 128),
        clusters=32,
        dim=256,
    ),
    "tiny": Preset(
        "tiny",
        ground_blocks=(16, 0, 32, 0, 64, 64),
        aerial_blocks=(16, 0, 32, 0, 64, 0, 64),
        clusters=8,
        dim=64,
    ),
}


class Backbone(nn.Module):
    """conv3×3 (+BN) + ReLU layers and max-pools; ``circular`` pads the width
    circularly (for 360° panoramas)."""

    def __init__(
        self, blocks: tuple[int, ...], batch_norm: bool, circular: bool
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 3
        for c in blocks:
            if c == 0:
                layers.append(nn.MaxPool2d(2))
                continue
            layers.append(nn.Conv2d(c_in, c, 3, padding=0, bias=not batch_norm))
            if batch_norm:
                layers.append(nn.BatchNorm2d(c))
            layers.append(nn.ReLU(inplace=True))
            c_in = c
        self.layers = nn.ModuleList(layers)
        self.circular = circular
        self.out_channels = c_in

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Channels-last runs the CPU's convolutions and batch norms ~1.4× faster.
        x = x.contiguous(memory_format=torch.channels_last)
        for layer in self.layers:
            if isinstance(layer, nn.Conv2d):
                mode = "circular" if self.circular else "replicate"
                x = F.pad(x, (1, 1, 0, 0), mode=mode)
                x = F.pad(x, (0, 0, 1, 1), mode="replicate")
            x = layer(x)
        return x


class CVMNet(nn.Module):
    """Ground and aerial images → unit descriptors of dimension ``preset.dim``."""

    def __init__(self, preset: Preset, panorama: bool = False) -> None:
        super().__init__()
        self.preset = preset
        self.ground = Backbone(
            preset.ground_blocks, preset.batch_norm, circular=panorama
        )
        self.aerial = Backbone(preset.aerial_blocks, preset.batch_norm, circular=False)
        if self.ground.out_channels != self.aerial.out_channels:
            raise ValueError("both branches must end with the same channel count")
        c = self.ground.out_channels
        self.ground_vlad = NetVLAD(c, preset.clusters)
        self.aerial_vlad = NetVLAD(c, preset.clusters)
        self.dropout = nn.Dropout(preset.dropout) if preset.dropout else nn.Identity()
        self.fc = nn.Linear(preset.clusters * c, preset.dim)
        self.to(memory_format=torch.channels_last)

    def _head(self, v: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.fc(self.dropout(v)), dim=1)

    def embed_ground(self, x: torch.Tensor) -> torch.Tensor:
        return self._head(self.ground_vlad(self.ground(x)))

    def embed_aerial(self, x: torch.Tensor) -> torch.Tensor:
        return self._head(self.aerial_vlad(self.aerial(x)))

    def forward(self, ground: torch.Tensor, aerial: torch.Tensor):
        return self.embed_ground(ground), self.embed_aerial(aerial)
