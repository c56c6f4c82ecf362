"""Figures the benchmark writes: matplotlib without a display, saved atomically.

Every figure (the boards, the analyses) goes through these two functions, so a killed run
never leaves half a PNG behind and no command needs a display.
"""

from __future__ import annotations

from pathlib import Path

from mbbench.atomic import atomic_path


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` as PNG atomically and close it."""
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    pyplot().close(fig)
    return path


def save_curve_panels(fig, axes, path: str | Path, ylabel: str = "normalised score") -> Path:
    """Finish a row of learning-curve panels (gradient steps on x, a legend each, the score on
    the first panel's y axis) and save them: the analyses' curve figures share this layout."""
    for ax in axes[0]:
        ax.set_xlabel("gradient steps", fontsize=7)
        ax.legend(fontsize=6)
    axes[0, 0].set_ylabel(ylabel)
    fig.tight_layout()
    return save_figure(fig, path)
