"""The tendency map as a picture: the regions of :mod:`bha_advisor.model.tendency` drawn by
matplotlib with labelled axes and a region legend, and the data-to-pixel mapping of that
picture (for the operating point drawn on it by the Rerun view and the thesis figures)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.model.tendency import K1_RANGE, LOG_ETA_PSI_RANGE, REGION_NAMES, tendency_grid

REGION_COLORS = np.array(
    [[90, 90, 90], [46, 139, 87], [70, 130, 180], [205, 92, 92], [218, 165, 32]], dtype=np.uint8
)  # boundary, I, II, III, IV
FIGURE_SIZE_IN = (4.4, 3.6)
FIGURE_DPI = 100
AXES_BOX = (0.17, 0.14, 0.78, 0.76)  # left, bottom, width, height (figure fractions)
MIN_ETA_PSI = 1e-300  # eta Psi below this is drawn at the bottom of the map (log10 of 0)


@dataclass(frozen=True)
class TendencyMap:
    """The tendency map as an RGB image with its axes, and the data-to-pixel mapping."""

    image: np.ndarray  # (H, W, 3) uint8
    origin_px: tuple[float, float]  # pixel of (K1_RANGE[0], 10**LOG_ETA_PSI_RANGE[0])
    px_per_k1: float
    px_per_decade: float  # pixels per decade of eta Psi, upwards (pixel y decreases)

    def pixel(self, k1: float, eta_psi: float) -> tuple[float, float]:
        """Pixel (x, y) of an operating point; eta Psi clamped to the map's range."""
        e = min(max(math.log10(max(eta_psi, MIN_ETA_PSI)), LOG_ETA_PSI_RANGE[0]), LOG_ETA_PSI_RANGE[1])
        return (
            self.origin_px[0] + (k1 - K1_RANGE[0]) * self.px_per_k1,
            self.origin_px[1] - (e - LOG_ETA_PSI_RANGE[0]) * self.px_per_decade,
        )


def tendency_map(model: StationaryModel) -> TendencyMap:
    """The regions I-IV drawn by matplotlib with labelled axes (k1, eta Psi) and a region legend."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    grid = tendency_grid(model)
    fig = Figure(figsize=FIGURE_SIZE_IN, dpi=FIGURE_DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes(AXES_BOX)
    ax.imshow(
        REGION_COLORS[grid.region],
        extent=(K1_RANGE[0], K1_RANGE[1], *LOG_ETA_PSI_RANGE),
        aspect="auto",
        interpolation="nearest",
    )
    ax.set_xlim(*K1_RANGE)
    ax.set_ylim(*LOG_ETA_PSI_RANGE)
    decades = list(range(int(LOG_ETA_PSI_RANGE[0]), int(LOG_ETA_PSI_RANGE[1]) + 1))
    ax.set_yticks(decades, [f"$10^{{{e}}}$" for e in decades])
    ax.set_xlabel("k1 = l1 / l  (bit to first stabilizer)")
    ax.set_ylabel("eta Psi (log)")
    ax.set_title(f"{model.formulation} formulation, upper stabilizer {model.upper}", fontsize=9)
    ax.legend(
        handles=[Patch(color=REGION_COLORS[r] / 255.0, label=REGION_NAMES[r]) for r in range(1, 5)],
        loc="upper right",
        fontsize=7,
        framealpha=0.9,
    )
    canvas.draw()  # type: ignore[no-untyped-call]
    rgba = canvas.buffer_rgba()  # type: ignore[no-untyped-call]
    img = np.asarray(rgba)[..., :3].copy()
    h = img.shape[0]
    x0, y0 = ax.transData.transform((K1_RANGE[0], LOG_ETA_PSI_RANGE[0]))
    x1, y1 = ax.transData.transform((K1_RANGE[1], LOG_ETA_PSI_RANGE[1]))
    return TendencyMap(
        img,
        (float(x0), float(h - y0)),
        float((x1 - x0) / (K1_RANGE[1] - K1_RANGE[0])),
        float((y1 - y0) / (LOG_ETA_PSI_RANGE[1] - LOG_ETA_PSI_RANGE[0])),
    )
