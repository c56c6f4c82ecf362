"""Step 4b (section 5.2.3, appendix E.1): the adaptive threshold on trajectory probabilities.

The trajectory probabilities are bimodal: trajectories like the seed's near 1, the rest lower.
The threshold is a local minimum (a valley) of a smooth density estimate of them:

* ``kde`` (the paper's text): a Gaussian KDE with Scott's-rule bandwidth
  (``scipy.stats.gaussian_kde``), evaluated on ``grid_size`` (512) points over [0, 1];
* ``poly`` (the authors' public code): a degree-``poly_degree`` (8) polynomial fitted to a
  ``poly_bins`` (100) bin histogram.

Local minima shallower than ``min_depth`` times the curve's maximum (scipy's peak prominence
of the negated curve), or outside the range of the data, are wiggles, not valleys, and are
ignored. Of the remaining valleys the
paper takes "the largest local minimum"; we read it as the one at the largest probability value
(``rightmost``, the default) and offer the lowest-density one (``deepest``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks
from scipy.stats import gaussian_kde

from mbbench.errors import MbbenchError


@dataclass(frozen=True)
class Threshold:
    """The chosen threshold (None: unimodal, no valley) and the curve it was read from."""

    value: float | None
    grid: np.ndarray
    density: np.ndarray


def density_curve(probs: np.ndarray, grid: np.ndarray, method: str = "kde",
                  bandwidth: float = 1.0, poly_bins: int = 100, poly_degree: int = 8
                  ) -> np.ndarray:
    """The smooth density of ``probs`` on ``grid`` (``bandwidth`` scales Scott's rule)."""
    probs = np.asarray(probs, dtype=np.float64)
    if method == "kde":
        if probs.size < 2 or np.ptp(probs) < 1e-9:
            return _spike(probs, grid)
        try:
            kde = gaussian_kde(probs, bw_method="scott")
            kde.set_bandwidth(kde.factor * bandwidth)
            return kde(grid)
        except np.linalg.LinAlgError:
            return _spike(probs, grid)
    if method == "poly":
        counts, edges = np.histogram(probs, bins=poly_bins, range=(0.0, 1.0), density=True)
        centres = (edges[:-1] + edges[1:]) / 2
        fit = np.polynomial.Polynomial.fit(centres, counts, deg=poly_degree)
        return np.maximum(fit(grid), 0.0)
    raise MbbenchError(f"unknown threshold method {method!r}; known: kde, poly")


def _spike(probs: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Degenerate density (all values equal): one peak, no valley."""
    centre = float(probs.mean()) if probs.size else 0.5
    return np.exp(-0.5 * ((grid - centre) / 0.01) ** 2)


def valleys(density: np.ndarray, min_depth: float) -> np.ndarray:
    """Grid indices of the local minima at least ``min_depth * max`` deep."""
    if density.max() <= 0:
        return np.array([], dtype=np.int64)
    minima, _ = find_peaks(-density, prominence=min_depth * density.max())
    return minima


def adaptive_threshold(
    probs: np.ndarray, method: str = "kde", valley: str = "rightmost", min_depth: float = 0.02,
    bandwidth: float = 1.0, grid_size: int = 512, poly_bins: int = 100, poly_degree: int = 8,
) -> Threshold:
    """The threshold that splits ``probs`` at a valley of their density."""
    grid = np.linspace(0.0, 1.0, grid_size)
    density = density_curve(probs, grid, method, bandwidth, poly_bins, poly_degree)
    found = valleys(density, min_depth)
    probs = np.asarray(probs)
    if probs.size:  # a polynomial can wiggle beyond the data; no valley there separates anything
        found = found[(grid[found] > probs.min()) & (grid[found] < probs.max())]
    if found.size == 0:
        return Threshold(None, grid, density)
    if valley == "rightmost":
        chosen = found[-1]
    elif valley == "deepest":
        chosen = found[np.argmin(density[found])]
    else:
        raise MbbenchError(f"unknown valley rule {valley!r}; known: rightmost, deepest")
    return Threshold(float(grid[chosen]), grid, density)
