"""A second, independent synthetic camera for the nadir detector's tests: a flat-coloured sea with swell.

Written apart from ``groundstation/sim/render.py`` (it shares none of its code or texture model) so
the detector is not only ever checked against the renderer it was developed on. Only the camera
conventions are shared: every pixel's ray is intersected with the sea plane z = 0 through
``perception.camera.camera_rotation`` (PX4 NED attitude, the thesis' belly mounting), so a swell
wavelength or a slick outline is given in ENU metres on the sea and the ground truth is known
exactly.

The picture: a uniform sea colour, one or two sinusoidal swell trains (any direction, wavelength in
metres, amplitude in grey levels) modulating the brightness of everything on the surface (oil too,
in proportion to its brightness: swell is shading), a hard-edged oil polygon (2 x 2 supersampled
coverage, so its edge is anti-aliased as a lens would), optional glint (a small saturated disk),
white vessels (rectangles) and foam streaks (thin bright lines), then Gaussian sensor noise per
channel. Pure and seeded: the same arguments give the same pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from groundstation.model import CameraModel, CameraPose
from groundstation.perception import camera as cam

BGR = tuple[float, float, float]

#: Sea colours (BGR) and their sensor noise (grey levels per channel).
SEAS: dict[str, tuple[BGR, float]] = {
    "blue": ((118.0, 96.0, 38.0), 3.0),          # the user's open-sea blue
    "coastal": ((96.0, 116.0, 98.0), 4.0),       # grey-green, turbid coastal water
    "choppy": ((176.0, 164.0, 140.0), 7.0),      # bright, sky-lit, choppy (noisier, plus a short chop)
}
#: Oil colours (BGR): dark enough to be darker than the deepest swell trough on every sea.
OILS: dict[str, BGR] = {
    "black": (34.0, 40.0, 46.0),    # the user's slick
    "brown": (25.0, 45.0, 72.0),    # heavy brown emulsion (Bonn code 5, "true colour" brown)
    "grey": (50.0, 51.0, 52.0),     # dark grey
}


@dataclass(frozen=True)
class Swell:
    """A sinusoidal swell train on the sea plane: direction the crests travel (deg clockwise from north)."""

    wavelength_m: float
    direction_deg: float = 0.0
    amplitude: float = 10.0  # grey levels on the sea colour
    phase: float = 0.0


@dataclass(frozen=True)
class Vessel:
    """A white hull: centre (ENU m), length, beam, heading (deg clockwise from north)."""

    east_m: float
    north_m: float
    length_m: float = 12.0
    beam_m: float = 4.0
    heading_deg: float = 0.0
    bgr: BGR = (236.0, 238.0, 240.0)


@dataclass(frozen=True)
class Foam:
    """A foam streak: a bright line segment on the sea (ENU m), width in metres."""

    start: tuple[float, float]
    end: tuple[float, float]
    width_m: float = 0.35
    strength: float = 0.55  # blend toward white


@dataclass(frozen=True)
class FlatSea:
    """What the camera looks at."""

    sea: BGR = SEAS["blue"][0]
    noise: float = 3.0
    swells: tuple[Swell, ...] = (Swell(4.0, 30.0, 10.0),)
    oil: tuple[Polygon, ...] = ()
    oil_bgr: BGR = OILS["black"]
    glints: tuple[tuple[float, float, float], ...] = ()  # (east, north, radius m), saturated white
    vessels: tuple[Vessel, ...] = ()
    foam: tuple[Foam, ...] = ()


def sea_points(pose: CameraPose, camera: CameraModel, du: float = 0.0, dv: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """ENU (east, north) of every pixel's ray on the sea plane (pixel centres shifted by du, dv); no distortion."""
    if camera.distortion:
        raise ValueError("flat_sea renders undistorted cameras only")
    cam.check_pose(pose)
    r = cam.camera_rotation(pose, camera)
    u = (np.arange(camera.width_px, dtype=np.float64) + du - camera.cx_px) / camera.fx_px
    v = (np.arange(camera.height_px, dtype=np.float64) + dv - camera.cy_px) / camera.fy_px
    x, y = u[None, :], v[:, None]
    down = r[2, 0] * x + r[2, 1] * y + r[2, 2]
    if np.any(down >= -1e-6):
        raise ValueError(f"pose {pose} sees the horizon: flat_sea renders views of the sea only")
    t = pose.alt_m / -down
    return pose.east_m + t * (r[0, 0] * x + r[0, 1] * y + r[0, 2]), pose.north_m + t * (r[1, 0] * x + r[1, 1] * y + r[1, 2])


def _inside(east: np.ndarray, north: np.ndarray, poly: Polygon) -> np.ndarray:
    """Even-odd point-in-polygon (exterior and holes), vectorised over the pixels."""
    out = np.zeros(east.shape, bool)
    for ring in (poly.exterior, *poly.interiors):
        pts = np.asarray(ring.coords)[:, :2]
        for (x0, y0), (x1, y1) in zip(pts[:-1], pts[1:]):
            if y0 == y1:
                continue
            crosses = (north >= min(y0, y1)) & (north < max(y0, y1))
            x_at = x0 + (north - y0) * (x1 - x0) / (y1 - y0)
            out ^= crosses & (east < x_at)
    return out


def _coverage(east: np.ndarray, north: np.ndarray, subsamples: list[tuple[np.ndarray, np.ndarray]],
              bounds: tuple[float, float, float, float], test) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Fraction of each pixel (2 x 2 subsamples) where ``test(east, north)`` holds, evaluated only in the
    window of pixels whose centres fall within ``bounds`` (ENU, grown by 2 m)."""
    acc = np.zeros(east.shape, np.float32)
    minx, miny, maxx, maxy = bounds
    near = (east >= minx - 2) & (east <= maxx + 2) & (north >= miny - 2) & (north <= maxy + 2)
    rows, cols = np.flatnonzero(near.any(axis=1)), np.flatnonzero(near.any(axis=0))
    if rows.size == 0:
        return acc
    win = np.s_[max(rows[0] - 2, 0):rows[-1] + 3, max(cols[0] - 2, 0):cols[-1] + 3]
    for se, sn in subsamples:
        acc[win] += test(se[win], sn[win])
    return acc / 4.0


def _in_rectangle(v: Vessel):  # type: ignore[no-untyped-def]
    h = math.radians(v.heading_deg)
    fwd, right = np.array([math.sin(h), math.cos(h)]), np.array([math.cos(h), -math.sin(h)])

    def test(east: np.ndarray, north: np.ndarray) -> np.ndarray:
        de, dn = east - v.east_m, north - v.north_m
        return (np.abs(de * fwd[0] + dn * fwd[1]) <= v.length_m / 2) & (np.abs(de * right[0] + dn * right[1]) <= v.beam_m / 2)
    return test


def _on_segment(f: Foam):  # type: ignore[no-untyped-def]
    a, b = np.asarray(f.start, float), np.asarray(f.end, float)
    d = b - a
    length2 = float(d @ d)

    def test(east: np.ndarray, north: np.ndarray) -> np.ndarray:
        s = np.clip(((east - a[0]) * d[0] + (north - a[1]) * d[1]) / length2, 0.0, 1.0)
        return np.hypot(east - a[0] - s * d[0], north - a[1] - s * d[1]) <= f.width_m / 2
    return test


def render(scene: FlatSea, pose: CameraPose, camera: CameraModel | None = None, seed: int = 0) -> np.ndarray:
    """The frame (BGR uint8) the camera at ``pose`` takes of ``scene``."""
    camera = camera or CameraModel()
    east, north = sea_points(pose, camera)
    sea = np.asarray(scene.sea, np.float32)
    grey_sea = float(sea @ np.array([0.114, 0.587, 0.299], np.float32))
    shade = np.zeros(east.shape, np.float32)
    for s in scene.swells:
        d = math.radians(s.direction_deg)
        along = east * math.sin(d) + north * math.cos(d)
        shade += (s.amplitude * np.sin(2 * math.pi * along / s.wavelength_m + s.phase)).astype(np.float32)
    img = np.broadcast_to(sea, east.shape + (3,)).astype(np.float32)
    subsamples = [sea_points(pose, camera, du, dv) for du in (-0.25, 0.25) for dv in (-0.25, 0.25)]

    def paint(img: np.ndarray, bounds: tuple[float, float, float, float], test, colour, strength: float = 1.0
              ) -> np.ndarray:  # type: ignore[no-untyped-def]
        cover = _coverage(east, north, subsamples, bounds, test)[..., None] * strength
        return img * (1 - cover) + np.asarray(colour, np.float32) * cover

    for poly in scene.oil:
        img = paint(img, poly.bounds, lambda e, n, p=poly: _inside(e, n, p), scene.oil_bgr)
    img *= (1.0 + shade / grey_sea)[..., None]  # swell is shading: it scales oil and sea alike
    for f in scene.foam:
        (x0, y0), (x1, y1) = f.start, f.end
        img = paint(img, (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)), _on_segment(f), (250.0,) * 3, f.strength)
    for v in scene.vessels:
        r = math.hypot(v.length_m, v.beam_m) / 2
        img = paint(img, (v.east_m - r, v.north_m - r, v.east_m + r, v.north_m + r), _in_rectangle(v), v.bgr)
    for ge, gn, radius in scene.glints:
        img = paint(img, (ge - radius, gn - radius, ge + radius, gn + radius),
                    lambda e, n, c=(ge, gn, radius): np.hypot(e - c[0], n - c[1]) <= c[2], (255.0,) * 3)
    rng = np.random.default_rng(seed)
    img += rng.normal(0.0, scene.noise, img.shape).astype(np.float32)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def irregular_slick(rng: np.random.Generator, centre: tuple[float, float], area_m2: float = 1000.0,
                    vertices: int = 9) -> Polygon:
    """A hard-edged, irregular (star-shaped, convex or not) polygon of ``area_m2`` around ``centre``."""
    angles = np.linspace(0, 2 * math.pi, vertices, endpoint=False) + rng.uniform(-0.25, 0.25, vertices)
    radii = rng.uniform(0.7, 1.3, vertices)
    elong, turn = rng.uniform(1.0, 1.8), rng.uniform(0, math.pi)
    x, y = radii * np.cos(angles) * elong, radii * np.sin(angles)
    x, y = x * math.cos(turn) - y * math.sin(turn), x * math.sin(turn) + y * math.cos(turn)
    unit = Polygon(np.column_stack((x, y)))
    k = math.sqrt(area_m2 / unit.area)
    return Polygon(np.column_stack((centre[0] + k * x, centre[1] + k * y)))


def view_centre(pose: CameraPose, camera: CameraModel | None = None) -> tuple[float, float]:
    """The sea point at the image centre (ENU m)."""
    camera = camera or CameraModel()
    (e, n), = cam.pixels_to_sea([[camera.cx_px, camera.cy_px]], pose, camera)
    return float(e), float(n)


def in_view(poly: Polygon, pose: CameraPose, camera: CameraModel | None = None, margin_px: float = 10.0) -> bool:
    """Whether every vertex of ``poly`` projects at least ``margin_px`` inside the frame."""
    camera = camera or CameraModel()
    uv = cam.sea_to_pixels(np.asarray(poly.exterior.coords)[:, :2], pose, camera)
    return bool(np.all((uv[:, 0] >= margin_px) & (uv[:, 0] <= camera.width_px - 1 - margin_px)
                       & (uv[:, 1] >= margin_px) & (uv[:, 1] <= camera.height_px - 1 - margin_px)))
