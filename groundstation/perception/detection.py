"""What the detector reports of one frame: slicks, the decoys it rejected and why (value types)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from shapely.geometry import Polygon


@dataclass(frozen=True)
class PixelSlick:
    """A detected slick: polygon with holes in full-resolution pixel coordinates."""

    polygon: Polygon
    contrast: float
    partial: bool
    area_px: float


@dataclass(frozen=True)
class Rejected:
    """A region that is not oil: ``kind`` is glint, vessel, foam, thin, shading or patch; ``reason`` says why."""

    polygon: Polygon
    kind: str
    reason: str


@dataclass(frozen=True)
class Detection:
    """What one frame shows. ``note`` explains an empty result."""

    slicks: tuple[PixelSlick, ...]
    rejected: tuple[Rejected, ...]
    width_px: int
    height_px: int
    modality: str
    threshold: float = math.nan
    noise: float = math.nan
    note: str = ""
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return bool(self.slicks)
