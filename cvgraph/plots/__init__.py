"""matplotlib figures, drawn from the files a run leaves behind."""

from __future__ import annotations

from pathlib import Path

from ..io import atomic_file


def write_figure(fig, path: Path, dpi: int, fmt: str = "png") -> Path:
    """Write ``fig`` to ``path`` atomically in ``fmt`` (the figure stays open)."""
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)
    return Path(path)


def save_figure(
    fig, folder: Path, name: str, formats=("png", "pdf"), dpi: int = 130
) -> list[Path]:
    """Write ``fig`` as ``folder/name.<ext>`` for each format, each file
    atomically, and close it."""
    import matplotlib.pyplot as plt

    paths = [
        write_figure(fig, Path(folder) / f"{name}.{ext}", dpi, ext) for ext in formats
    ]
    plt.close(fig)
    return paths
