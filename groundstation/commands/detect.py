"""``groundstation detect SOURCE --out DIR``: find slicks in an image, a video, a folder or a live stream.

Writes ``DIR/slick.geojson`` (WGS84 FeatureCollection, one Polygon feature per slick with
its confidence; ``groundstation plan`` reads it unchanged), ``DIR/overlay.png`` (the
frame with the most oil, slick contours in red, partial ones in orange, rejected decoys
in yellow with their kind) and ``DIR/summary.json`` (frames, detections, rejections,
events, timing). Poses come from ``--pose`` (one fixed pose) or ``--telemetry`` (a
``.tlog`` / ``.ulg`` interpolated at each frame's time); without either, slicks are
found in pixels only and ``slick.geojson`` is not written.

Masks: for an image, ``DIR/mask.png``; for a folder of images, ``DIR/masks/<image stem>.png`` for every
image (one progress line per image on stderr; an image that cannot be read or processed gets a line
saying so and the batch goes on) and ``DIR/masks_overview.jpg``, every image small with its oil tinted
red, for review at a glance (:mod:`groundstation.commands.detect_masks`). Each mask is 8-bit, 0 or 255 (oil), the image's size: the slicks the
modality reports, rasterised.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from groundstation.commands.arguments import accept_negative_values, numbers, output_folder, write_error
from groundstation.errors import GroundStationError, InputError, PerceptionError, PoseError, VideoError

if TYPE_CHECKING:  # numpy, OpenCV and the perception core are imported where used: `--help` stays cheap
    import numpy as np

    from groundstation.commands.detect_masks import MaskWriter

    from groundstation.geo import LocalFrame
    from groundstation.model import CameraModel, CameraPose, Spill

log = logging.getLogger(__name__)

THESIS_HFOV_DEG = math.degrees(2 * math.atan(644.0 / 568.238))
#: Below this height above home the camera is taken to be on the ground (or just lifting off).
MIN_AIRBORNE_M = 5.0
#: How long the host name of a stream URL may take to resolve before the stream is tried anyway.
RESOLVE_TIMEOUT_S = 5.0


def _pose_arg(text: str) -> tuple[float, ...]:
    values = numbers(text, 6, "six finite numbers LAT,LON,ALT,ROLL,PITCH,YAW (degrees, metres)",
                     "-33.85,151.21,60,0,0,0")
    if not (abs(values[0]) < 90 and abs(values[1]) <= 180):
        raise argparse.ArgumentTypeError(f"{text!r}: latitude/longitude out of range")
    return values


def register(subparsers: argparse._SubParsersAction) -> None:
    p = accept_negative_values(subparsers.add_parser(
        "detect", help="detect oil slicks in images / video / a stream and georeference them",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None))
    p.add_argument("source", help="image, video file, folder of images, or stream URL (udp://, rtsp://, http://)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--pose", type=_pose_arg, metavar="LAT,LON,ALT,ROLL,PITCH,YAW",
                       help="camera pose: degrees and metres, ALT above the sea, attitude as PX4 reports it "
                            "(NED, yaw clockwise from north)")
    where.add_argument("--telemetry", type=Path, metavar="LOG", help="a .tlog or .ulg log giving the pose per frame")
    p.add_argument("--time-offset-s", "--time-offset", type=float, default=0.0, metavar="S",
                   help="log time of the video's t = 0, in seconds after the log's first sample")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder (created; checked before any frame is read)")
    p.add_argument("--modality", choices=("visible", "sar", "thermal", "oblique"), default="visible",
                   help="visible: nadir camera over open water; oblique: colour photo looking obliquely, "
                        "sky possible; sar; thermal (default: visible)")
    p.add_argument("--oblique-detector", choices=("segmenter", "colour-axis"), default="segmenter",
                   help="with --modality oblique: the trained segmenter (default) or the untrained colour-axis rules")
    p.add_argument("--polarity", choices=("dark", "bright", "both"), default=None,
                   help="oil darker or brighter than the sea (default: the modality's)")
    p.add_argument("--hfov-deg", "--hfov", type=float, default=None, metavar="DEG",
                   help=f"horizontal field of view when the frame is not the thesis' 1288 x 964 camera "
                        f"(default: the thesis lens, {THESIS_HFOV_DEG:.1f} deg)")
    p.add_argument("--every", type=int, default=1, metavar="N", help="process every Nth frame")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop after N processed frames")
    p.add_argument("--fps", type=float, default=1.0, help="nominal frame rate of an image folder")
    p.set_defaults(func=run)


def camera_for(width_px: int, height_px: int, hfov_deg: float | None = None) -> CameraModel:
    """The thesis camera for its own size; otherwise a centred pinhole of the given (or the thesis') FOV."""
    from groundstation.model import CameraModel

    base = CameraModel()
    if hfov_deg is None and (width_px, height_px) == (base.width_px, base.height_px):
        return base
    fov = hfov_deg if hfov_deg is not None else THESIS_HFOV_DEG
    if not 1.0 < fov < 179.0:
        raise InputError(f"--hfov-deg {fov} is not a field of view in degrees (1..179)")
    f = (width_px / 2.0) / math.tan(math.radians(fov) / 2.0)
    return replace(base, width_px=width_px, height_px=height_px, fx_px=f, fy_px=f,
                   cx_px=width_px / 2.0, cy_px=height_px / 2.0)


@dataclass
class _Run:
    """What the command accumulates while it reads frames (shell state, not part of the core)."""

    frames: int = 0
    processed: int = 0
    georeferenced: int = 0
    with_slicks: int = 0
    posed: int = 0
    alt_range_m: tuple[float, float] = (math.inf, -math.inf)
    problems: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    best: tuple[float, int, Any, Any] = (-1.0, -1, None, None)
    notes: list[str] = field(default_factory=list)
    detect_s: float = 0.0
    last: Any = None  # the Detection of the frame just processed (None when it failed)

    def problem(self, msg: str) -> None:
        if len(self.problems) < 50:
            self.problems.append(msg)
        log.warning(msg)


def run(args: argparse.Namespace) -> int:
    from groundstation.io.telemetry import read_telemetry
    from groundstation.commands.detect_masks import MaskWriter
    from groundstation.perception import fusion
    from groundstation.perception.detect import params_for
    from groundstation.perception.video import open_source

    params = params_for(args.modality, args.polarity)
    segmented = params.modality == "oblique" and getattr(args, "oblique_detector", "segmenter") == "segmenter"
    if args.every < 1 or (args.max_frames is not None and args.max_frames < 1):
        raise InputError("--every and --max-frames must be at least 1")
    frame, fixed_pose = _fixed_pose(args.pose)
    buffer = None
    if args.telemetry is not None:
        buffer = read_telemetry(args.telemetry)
        frame = buffer.frame
    check_stream_host(args.source)
    source = open_source(args.source, fps=args.fps)
    try:
        output_folder(args.out)
        masks = MaskWriter.for_source(source, args.out)
    except (InputError, OSError) as exc:
        source.close()
        if isinstance(exc, OSError):
            raise write_error(Path(exc.filename or args.out), exc) from exc
        raise
    state = _Run()
    oil_map = fusion.empty_map(frame) if frame is not None else None
    single: list[Spill] = []
    camera: CameraModel | None = None
    t_start = time.perf_counter()
    try:
        for name, t, image in _named_frames(source, masks):
            state.frames += 1
            if (state.frames - 1) % args.every:
                continue
            if camera is None:
                camera = camera_for(image.shape[1], image.shape[0], args.hfov_deg)
            pose = _pose_at(t, fixed_pose, buffer, args.time_offset_s, state)
            result = _process(image, t, pose, camera, params, frame, state, segmented)
            if masks is not None:
                masks.write(name, image, state.last)
            if result is not None and oil_map is not None and pose is not None:
                oil_map = fusion.fuse(oil_map, result, pose, camera, key=f"{source.name}:{state.frames - 1}",
                                      params=fusion.FusionParams(cell_m=oil_map.cell_m))
                single.append(result)
            if args.max_frames is not None and state.processed >= args.max_frames:
                break
    finally:
        source.close()
    elapsed = time.perf_counter() - t_start
    for event in getattr(source, "events", []):
        state.problem(event)
    if state.processed == 0:
        raise PerceptionError(f"no frame of {args.source} could be processed: {'; '.join(state.problems[:3])}")
    if masks is not None:
        masks.finish()
    spill = _final_spill(single, oil_map)
    why = why_none_georeferenced(state, buffer, args) if spill is None or not spill.polygons else None
    if why:
        state.problems.append(why)
    try:
        status = _write_outputs(args, state, spill, camera, params.modality, elapsed)
    except OSError as exc:
        raise write_error(Path(exc.filename or args.out), exc) from exc
    if why:
        print(f"no georeferenced slick: {why}", flush=True)
    return status


def check_stream_host(spec: str) -> None:
    """A stream URL whose host name does not resolve: say so in one line (not "nothing answered within 5 s")."""
    import concurrent.futures
    import socket
    from urllib.parse import urlsplit

    from groundstation.perception.video import STREAM_SCHEMES

    if not spec.lower().startswith(STREAM_SCHEMES):
        return
    try:
        host = urlsplit(spec).hostname
    except ValueError as exc:
        raise VideoError(f"{spec} is not a valid stream URL ({exc})") from exc
    if not host or host == "@":
        return
    pool = concurrent.futures.ThreadPoolExecutor(1)
    try:
        pool.submit(socket.getaddrinfo, host, None).result(timeout=RESOLVE_TIMEOUT_S)
    except socket.gaierror as exc:
        raise VideoError(f"cannot open stream {spec}: the host name {host!r} did not resolve ({exc.strerror}); "
                         "check the camera's name or give its IP address") from exc
    except concurrent.futures.TimeoutError:
        log.warning("resolving %s took over %.0f s; trying the stream anyway", host, RESOLVE_TIMEOUT_S)
    finally:
        pool.shutdown(wait=False)


def why_none_georeferenced(state: _Run, buffer: Any, args: argparse.Namespace) -> str | None:
    """Why frames with oil gave no georeferenced slick, when a pose source was given; None when nothing to say."""
    if state.with_slicks == 0 or (args.pose is None and args.telemetry is None):
        return None
    if state.posed == 0:
        first = state.problems[0] if state.problems else "no pose at any frame's time"
        hint = ""
        if buffer is not None:
            start, end = buffer.span_s
            hint = (f"; the log covers {end - start:.0f} s and video t = 0 is its first sample + --time-offset-s "
                    f"({args.time_offset_s:g} s)")
        return f"no frame had a pose ({first}){hint}"
    low, high = state.alt_range_m
    if high < MIN_AIRBORNE_M:
        text = (f"the camera was {low:.1f} to {high:.1f} m above home at the frames' times, below "
                f"{MIN_AIRBORNE_M:g} m: on the ground, its footprint too small to hold a slick")
        if buffer is not None:
            airborne = buffer.time_above_s(MIN_AIRBORNE_M)
            text += (f"; the log is above {MIN_AIRBORNE_M:g} m from {airborne[0]:.0f} s to {airborne[1]:.0f} s after "
                     f"its first sample: give --time-offset-s S, the log time of the video's start (now "
                     f"{args.time_offset_s:g} s)" if airborne is not None else
                     f"; the log never climbs above {MIN_AIRBORNE_M:g} m: is it this flight's log?")
        return text
    return (f"the oil found in {state.with_slicks} frame(s) fell above the horizon or under 0.5 m2 on the sea "
            f"(camera {low:.1f} to {high:.1f} m above the sea): check --pose / the log's attitude and --hfov-deg")


def _fixed_pose(pose_arg: tuple[float, ...] | None) -> tuple[LocalFrame | None, CameraPose | None]:
    from groundstation.geo import LocalFrame
    from groundstation.model import CameraPose

    if pose_arg is None:
        return None, None
    lat, lon, alt, roll, pitch, yaw = pose_arg
    if alt <= 0:
        raise InputError(f"--pose altitude {alt:g} m: the camera must be above the sea; give ALT > 0, metres above "
                         "the sea (LAT,LON,ALT,ROLL,PITCH,YAW)")
    return LocalFrame(lat, lon), CameraPose(0.0, 0.0, alt, roll, pitch, yaw)


def _pose_at(t: float, fixed: CameraPose | None, buffer: Any, offset_s: float, state: _Run) -> CameraPose | None:
    if fixed is not None:
        return replace(fixed, time_s=t)
    if buffer is None:
        return None
    try:
        return buffer.at(buffer.span_s[0] + offset_s + t)
    except PoseError as exc:
        state.problem(f"frame at t={t:.2f} s: {exc}")
        return None


def _gsd(pose: CameraPose | None, camera: CameraModel | None) -> float | None:
    """The frame's ground sample distance when its pose is known (lets the detector tell a slick from a hull)."""
    from groundstation.perception.camera import ground_sample_distance_m

    if pose is None or camera is None:
        return None
    try:
        return ground_sample_distance_m(pose, camera)
    except GroundStationError:
        return None


def _process(image: np.ndarray, t: float, pose: CameraPose | None, camera: CameraModel, params: Any,
             frame: LocalFrame | None, state: _Run, segmented: bool = False) -> Spill | None:
    """Detect (and georeference) one frame; per-frame failures are recorded, never raised."""
    from groundstation.perception.detect import detect
    from groundstation.perception.fusion import georeference
    from groundstation.perception.oblique import detect_segmented
    from groundstation.perception.working_image import check_frame

    t0 = time.perf_counter()
    state.last = None
    try:
        det = detect_segmented(check_frame(image), params) if segmented else detect(
            image, params=params, metres_per_px=_gsd(pose, camera))
    except PerceptionError as exc:
        state.problem(f"frame at t={t:.2f} s: {exc}")
        return None
    state.last = det
    state.detect_s += time.perf_counter() - t0
    state.processed += 1
    for kind, n in det.counts.items():
        state.counts[kind] = state.counts.get(kind, 0) + n
    area = sum(s.area_px for s in det.slicks)
    if det.slicks:
        state.with_slicks += 1
    elif det.note and len(state.notes) < 5:
        state.notes.append(f"t={t:.2f} s: {det.note}")
    if area > state.best[0]:
        state.best = (area, state.frames - 1, image, det)
    if pose is None or frame is None:
        return None
    state.posed += 1
    state.alt_range_m = (min(state.alt_range_m[0], pose.alt_m), max(state.alt_range_m[1], pose.alt_m))
    try:
        spill = georeference(det, pose, camera, frame, source=f"frame {state.frames - 1}")
    except (PoseError, GroundStationError) as exc:
        state.problem(f"frame at t={t:.2f} s: cannot georeference: {exc}")
        return None
    state.georeferenced += 1
    return spill


def _named_frames(source: Any, masks: MaskWriter | None) -> Any:
    """(name, t, frame) of a source: a folder's files one by one (an unreadable one is reported and
    skipped), an image's file name, ``frame_N`` for the frames of a video or stream."""
    from groundstation.perception.video import FolderSource, read_image

    if isinstance(source, FolderSource):
        for i, path in enumerate(source.files):
            image = read_image(path, source.events)
            if image is None:
                if masks is not None:
                    masks.skipped(path, "not an image OpenCV can decode")
                continue
            yield path.name, i / source.fps, image
        return
    label = getattr(source, "path", None)
    for i, (t, image) in enumerate(source):
        yield (Path(label).name if label is not None and i == 0 else f"frame_{i}"), t, image


def _final_spill(single: list[Spill], oil_map: Any) -> Spill | None:
    """One georeferenced frame: its slicks as they are; several: the fused map's slicks."""
    from groundstation.perception.fusion import map_to_spill

    if not single:
        return None
    if len(single) == 1:
        return single[0]
    return map_to_spill(oil_map)


def slick_geojson(spill: Spill) -> dict[str, Any]:
    """RFC 7946 FeatureCollection (WGS84, exterior rings counter-clockwise) of a Spill's polygons."""
    from shapely.geometry import mapping
    from shapely.geometry.polygon import orient

    features = []
    conf = spill.confidence if len(spill.confidence) == len(spill.polygons) else (None,) * len(spill.polygons)
    for i, (poly, c) in enumerate(zip(spill.polygons, conf)):
        wgs = orient(spill.frame.geom_to_wgs84(poly), 1.0)
        geometry = _rounded(mapping(wgs))
        props: dict[str, Any] = {"name": f"slick {i + 1}", "area_m2": round(poly.area, 2), "source": spill.source}
        if c is not None:
            props["confidence"] = round(float(c), 3)
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
    return {"type": "FeatureCollection", "features": features}


def _rounded(obj: Any) -> Any:
    if isinstance(obj, float):
        return round(obj, 8)
    if isinstance(obj, (list, tuple)):
        return [_rounded(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    return obj


def draw_overlay(image: np.ndarray, det: Any) -> np.ndarray:
    """The frame (as BGR 8-bit) with slicks (red; partial: orange) and rejected decoys (yellow, labelled)."""
    import cv2
    import numpy as np

    from groundstation.sim.render import to_bgr8

    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    out = to_bgr8(image if image.ndim == 3 or image.dtype != np.uint8 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)).copy()
    thick = max(1, round(max(out.shape[:2]) / 500))
    for r in det.rejected:
        _poly_lines(out, r.polygon, (0, 230, 255), thick)
        x, y = (int(v) for v in np.asarray(r.polygon.exterior.coords)[:, :2].min(axis=0))
        cv2.putText(out, r.kind, (max(0, x), max(10, y - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.35 * thick, (0, 230, 255), 1,
                    cv2.LINE_AA)
    for s in det.slicks:
        _poly_lines(out, s.polygon, (0, 140, 255) if s.partial else (0, 0, 255), 2 * thick)
    return out


def _poly_lines(img: np.ndarray, poly: Any, colour: tuple[int, int, int], thick: int) -> None:
    import cv2
    import numpy as np

    rings = [poly.exterior, *poly.interiors]
    pts = [np.round(np.asarray(r.coords)[:, :2]).astype(np.int32) for r in rings]
    cv2.polylines(img, pts, True, colour, thick, cv2.LINE_AA)


def _write_outputs(args: argparse.Namespace, state: _Run, spill: Spill | None, camera: CameraModel | None,
                   modality: str, elapsed_s: float) -> int:
    import cv2

    out: Path = args.out
    _, best_index, best_image, best_det = state.best
    if best_image is not None:
        cv2.imwrite(str(out / "overlay.png"), draw_overlay(best_image, best_det))
    if spill is not None:
        (out / "slick.geojson").write_text(json.dumps(slick_geojson(spill), indent=1) + "\n")
    elif args.pose is None and args.telemetry is None:
        state.problem("no --pose or --telemetry: slicks found in pixels only, slick.geojson not written")
    summary = {
        "source": str(args.source), "modality": modality,
        "detector": getattr(args, "oblique_detector", "segmenter") if modality == "oblique" else "rules",
        "frames_read": state.frames,
        "frames_processed": state.processed, "frames_georeferenced": state.georeferenced,
        "frames_with_slicks": state.with_slicks, "overlay_frame": best_index,
        "slicks": [] if spill is None else [
            {"area_m2": round(p.area, 2), "confidence": round(c, 3) if c is not None else None}
            for p, c in zip(spill.polygons, spill.confidence or (None,) * len(spill.polygons))],
        "total_area_m2": 0.0 if spill is None else round(spill.area_m2, 2),
        "pixel_slicks_in_overlay_frame": [] if best_det is None else [
            {"area_px": round(s.area_px, 1), "contrast": round(s.contrast, 3), "partial": s.partial}
            for s in best_det.slicks],
        "rejected_counts": state.counts, "notes": state.notes, "problems": state.problems,
        "camera": None if camera is None else {
            "width_px": camera.width_px, "height_px": camera.height_px, "fx_px": round(camera.fx_px, 3),
            "fy_px": round(camera.fy_px, 3), "cx_px": camera.cx_px, "cy_px": camera.cy_px},
        "elapsed_s": round(elapsed_s, 3),
        "fps_end_to_end": round(state.processed / elapsed_s, 2) if elapsed_s > 0 else None,
        "detect_ms_per_frame": round(1000 * state.detect_s / max(state.processed, 1), 3),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    n = len(spill.polygons) if spill is not None else 0
    print(f"{state.processed} frame(s), {state.with_slicks} with oil; {n} georeferenced slick(s)"
          f"{'' if spill is None else f' ({spill.area_m2:.0f} m2)'} -> {out}")
    return 0
