"""matplotlib figures, drawn from the files a run leaves behind."""

from __future__ import annotations

from pathlib import Path

from ..io import atomic_file


def save_figure(
    fig, folder: Path, name: str, formats=("png", "pdf"), dpi: int = 130
) -> list[Path]:
    """Write ``fig`` as ``folder/name.<ext>`` for each format, each file
    atomically, and close it."""
    import matplotlib.pyplot as plt

    paths = []
    for ext in formats:
        paths.append(Path(folder) / f"{name}.{ext}")
        with atomic_file(paths[-1]) as tmp:
            fig.savefig(tmp, dpi=dpi, format=ext)
    plt.close(fig)
    return paths
