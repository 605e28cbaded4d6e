"""``groundstation detect ... --out DIR``'s masks: DIR/mask.png for an image; for a folder, DIR/masks/<stem>.png
per image and DIR/masks_overview.jpg (past :data:`PER_SHEET` images, ``masks_overview_1.jpg``, ``_2``...): every image small, its oil tinted red and outlined, its name and oil share under it, so an
operator reviews a survey at a glance. :func:`contact_sheet` (pure) draws one sheet.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.commands.arguments import write_error

#: Images per overview sheet (8 columns x 6 rows) and the size each is fitted into (pixels).
PER_SHEET = 48
COLUMNS = 8
TILE_W, TILE_H = 192, 144
LABEL_H = 20


@dataclass(frozen=True)
class Tile:
    """One image on the overview: its name, a thumbnail (BGR) and mask (bool) of the same size, or a note."""

    name: str
    thumb: np.ndarray | None
    mask: np.ndarray | None
    note: str = ""


def thumbnail(image: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The image (grey, BGR or BGRA, 8 or 16 bit) and its 0/255 mask fitted into TILE_W x TILE_H."""
    import cv2

    img = image
    if img.dtype != np.uint8:
        img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    scale = min(TILE_W / img.shape[1], TILE_H / img.shape[0])
    size = (max(1, round(img.shape[1] * scale)), max(1, round(img.shape[0] * scale)))
    small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    small_mask = cv2.resize(mask, size, interpolation=cv2.INTER_NEAREST) > 0
    return small, small_mask


def contact_sheet(tiles: list[Tile]) -> np.ndarray:
    """One sheet (BGR uint8): the tiles in rows of COLUMNS, oil tinted red with its outline, each labelled
    with its name and oil share (or its note, on grey, for an image without a mask)."""
    import cv2

    cols = min(COLUMNS, max(1, len(tiles)))
    rows = max(1, -(-len(tiles) // cols))
    sheet = np.full((rows * (TILE_H + LABEL_H), cols * TILE_W, 3), 32, np.uint8)
    for k, tile in enumerate(tiles):
        y0, x0 = (k // cols) * (TILE_H + LABEL_H), (k % cols) * TILE_W
        label = tile.name
        if tile.thumb is None or tile.mask is None:
            sheet[y0:y0 + TILE_H, x0:x0 + TILE_W] = 96
            cv2.putText(sheet, tile.note[:30], (x0 + 6, y0 + TILE_H // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.38,
                        (255, 255, 255), 1, cv2.LINE_AA)
        else:
            h, w = tile.mask.shape
            oy, ox = y0 + (TILE_H - h) // 2, x0 + (TILE_W - w) // 2
            view = tile.thumb.copy()
            view[tile.mask] = (0.5 * view[tile.mask] + (0, 0, 127.5)).astype(np.uint8)
            contours, _ = cv2.findContours(tile.mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(view, contours, -1, (0, 0, 255), 1)
            sheet[oy:oy + h, ox:ox + w] = view
            label = f"{tile.name[:20]} {np.count_nonzero(tile.mask) / tile.mask.size:.0%} oil"
        cv2.putText(sheet, label, (x0 + 4, y0 + TILE_H + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (230, 230, 230), 1,
                    cv2.LINE_AA)
    return sheet


@dataclass
class MaskWriter:
    """Writes each frame's slick mask (0/255, the frame's size): DIR/mask.png for an image,
    DIR/masks/<stem>.png for a folder, with a progress line per image on stderr, and for a folder
    the overview sheets at the end (:meth:`finish`)."""

    folder: Path
    single: bool
    total: int
    done: int = 0
    names: set[str] = field(default_factory=set)
    tiles: list[Tile] = field(default_factory=list)
    sheets: list[Path] = field(default_factory=list)

    @classmethod
    def for_source(cls, source: Any, out: Path) -> MaskWriter | None:
        from groundstation.perception.video import FolderSource, ImageSource

        if isinstance(source, ImageSource):
            return cls(out, True, 1)
        if isinstance(source, FolderSource):
            (out / "masks").mkdir(exist_ok=True)
            return cls(out / "masks", False, len(source.files))
        return None

    def skipped(self, path: Path, why: str) -> None:
        self.done += 1
        self._tile(Tile(path.name, None, None, "unreadable: no mask"))
        print(f"[{self.done}/{self.total}] {path.name}: {why}; skipped, no mask", file=sys.stderr, flush=True)

    def write(self, name: str, image: Any, det: Any) -> None:
        import cv2

        from groundstation.perception.detect import slick_mask

        self.done += 1
        if det is None:
            self._tile(Tile(name, None, None, "not processed: no mask"))
            print(f"[{self.done}/{self.total}] {name}: could not be processed (see summary.json problems); no mask",
                  file=sys.stderr, flush=True)
            return
        stem = Path(name).stem
        file_name = "mask.png" if self.single else f"{stem if stem not in self.names else name}.png"
        self.names.add(stem)
        mask = slick_mask(det) * np.uint8(255)
        path = self.folder / file_name
        if not cv2.imwrite(str(path), mask):
            raise write_error(path, OSError(f"OpenCV could not write {path}"))
        if not self.single:
            self._tile(Tile(name, *thumbnail(image, mask)))
            print(f"[{self.done}/{self.total}] {name}: {len(det.slicks)} slick(s), {np.count_nonzero(mask) / mask.size:.1%} "
                  f"of the image oil -> {path}", file=sys.stderr, flush=True)

    def _tile(self, tile: Tile) -> None:
        if self.single:
            return
        self.tiles.append(tile)
        if len(self.tiles) == PER_SHEET:  # a full sheet is written at once: memory stays one sheet's
            self._flush()

    def _flush(self) -> None:
        import cv2

        number = len(self.sheets) + 1
        many = self.total > PER_SHEET
        path = self.folder.parent / (f"masks_overview_{number}.jpg" if many else "masks_overview.jpg")
        if not cv2.imwrite(str(path), contact_sheet(self.tiles), [cv2.IMWRITE_JPEG_QUALITY, 88]):
            raise write_error(path, OSError(f"OpenCV could not write {path}"))
        self.sheets.append(path)
        self.tiles = []

    def finish(self) -> list[Path]:
        """For a folder: the last overview sheet; every sheet written (DIR/masks_overview.jpg, or
        DIR/masks_overview_1.jpg, _2... for more than PER_SHEET images)."""
        if self.tiles:
            self._flush()
        if self.sheets:
            print(f"overview of {self.done} image(s): {', '.join(str(p) for p in self.sheets)}", file=sys.stderr,
                  flush=True)
        return list(self.sheets)
