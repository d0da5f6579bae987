"""Figures: efficiency curves as SVG and PNG (matplotlib, no screen needed)."""

from __future__ import annotations

from pathlib import Path

from hierarl.experiments.rundir import atomic_file

__all__ = ["plot_efficiency"]


def plot_efficiency(curves: dict[str, list[float]], block: int, path: "str | Path",
                    title: str = "") -> list[Path]:
    """Mean efficiency per block against trials, one line per curve, written as `path`.svg/.png.

    The y axis starts at 1 (optimal) so that the distance from optimal reads directly.
    """
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    for label, blocks in curves.items():
        x = [block * (i + 1) for i in range(len(blocks))]
        ax.plot(x, blocks, marker="o", markersize=2.5, linewidth=1.2, label=label)
    ax.axhline(1.0, color="0.6", linewidth=0.8, linestyle="--")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"mean efficiency per block of {block}\n(primitive steps / minimum steps)")
    top = max((max(b) for b in curves.values() if b), default=2.0)
    ax.set_ylim(0.9, max(2.0, min(top * 1.05, 50.0)))
    if title:
        ax.set_title(title)
    if len(curves) > 1:
        ax.legend()
    path = Path(path)
    written = []
    for ext in ("svg", "png"):
        target = path.with_suffix(f".{ext}")
        with atomic_file(target) as f:  # never through a link planted in a run directory
            fig.savefig(f, format=ext, dpi=120,
                        metadata={"Date": None} if ext == "svg" else None)
        written.append(target)
    return written
