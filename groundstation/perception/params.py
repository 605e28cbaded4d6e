"""The detector's settings: one :class:`DetectorParams` per modality, never per image."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

from groundstation.errors import PerceptionError

Modality = Literal["visible", "sar", "thermal", "oblique"]
Polarity = Literal["dark", "bright", "both"]


@dataclass(frozen=True)
class DetectorParams:
    """One modality's detector settings (fractions are of the working image's area)."""

    modality: Modality
    polarity: Polarity = "dark"
    working_size_px: int = 384
    smooth_sigma_px: float = 1.0
    min_contrast: float = 0.08
    k_sigma: float = 3.0
    open_px: int = 3
    close_px: int = 5
    min_area_frac: float = 1e-3
    min_hole_frac: float = 2e-4
    simplify_px: float = 0.7
    saturated_level: float = 250.0
    glint_max_area_frac: float = 5e-4
    vessel_max_area_frac: float = 0.06
    vessel_max_area_m2: float = 600.0  # a 60 x 10 m ship; used when the caller knows the pixels' size
    vessel_min_solidity: float = 0.6
    vessel_min_contrast: float = 0.45
    foam_max_width_px: float | None = 2.5
    decoy_min_contrast: float = 0.2
    min_edge_step: float = 0.28
    grow_to_guard: bool = False  # hysteresis: blobs above Otsu's level grow through pixels above the guard
    bounded_texture: bool = False  # swell-proof noise: also the sea side's 99th percentile (threshold.noise_rel)
    swell_cells: int = 0  # background: median of k x k block medians, so a swell trough is not taken for oil


#: The one parameter set per modality.
PARAMS: dict[str, DetectorParams] = {
    "visible": DetectorParams("visible", min_contrast=0.12, k_sigma=3.5, bounded_texture=True, swell_cells=3),
    "sar": DetectorParams("sar", smooth_sigma_px=1.5, min_contrast=0.15, k_sigma=4.0, open_px=0, close_px=3,
                          min_area_frac=4e-4, working_size_px=256, foam_max_width_px=None,
                          vessel_min_contrast=0.9, decoy_min_contrast=0.6),
    "thermal": DetectorParams("thermal", polarity="bright", min_contrast=0.01, k_sigma=4.0,
                              vessel_min_contrast=0.12, decoy_min_contrast=0.008),
    # colour photos looking obliquely, sky possible (perception/oblique.py): contrasts are CIELAB
    # units along the oil axis; wide closing and few holes, as a slick's reported outline is
    "oblique": DetectorParams("oblique", min_contrast=8.0, k_sigma=3.0, open_px=3, close_px=15,
                              min_area_frac=5e-3, min_hole_frac=5e-3, simplify_px=1.0,
                              vessel_min_contrast=math.inf, decoy_min_contrast=10.0, min_edge_step=0.0,
                              grow_to_guard=True),
}


def params_for(modality: str, polarity: Polarity | None = None) -> DetectorParams:
    """The modality's parameter set, optionally with another polarity (thermal: warm or cold oil)."""
    if modality not in PARAMS:
        raise PerceptionError(f"unknown modality {modality!r}: expected one of {', '.join(PARAMS)}")
    base = PARAMS[modality]
    return replace(base, polarity=polarity) if polarity else base
