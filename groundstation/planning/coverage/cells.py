"""Boustrophedon cell decomposition (pure): legs grouped into cells, and the four snakes through a cell."""

from __future__ import annotations

import numpy as np


def boustrophedon_cells(band: np.ndarray, x_lo: np.ndarray, x_hi: np.ndarray) -> np.ndarray:
    """Cell id of every leg (legs sorted by band, then x): the boustrophedon decomposition.

    A leg continues the cell of the leg below it when they overlap along the sweep and
    each is the other's only overlapping leg in the neighbouring band; a split or merge
    of the slick (concavity, hole, separate slick) starts new cells.
    """
    big = 4.0 * (np.abs(x_lo).max() + np.abs(x_hi).max() + 1.0)
    key_lo, key_hi = band * big + x_lo, band * big + x_hi
    def overlapping(offset: int) -> tuple[np.ndarray, np.ndarray]:
        first = np.searchsorted(key_hi, (band + offset) * big + x_lo, "right")
        stop = np.searchsorted(key_lo, (band + offset) * big + x_hi, "left")
        return first, np.maximum(stop - first, 0)
    below, n_below = overlapping(-1)
    _, n_above = overlapping(+1)
    cell = np.empty(len(band), int)
    n_cells = 0
    for i in range(len(band)):
        p = below[i]
        if n_below[i] == 1 and n_above[p] == 1:
            cell[i] = cell[p]
        else:
            cell[i], n_cells = n_cells, n_cells + 1
    return cell


def cell_variants(a: np.ndarray, b: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four snakes through one cell's legs (band order, each given left -> right): from either end band, either side."""
    variants = []
    for legs_a, legs_b in ((a, b), (a[::-1], b[::-1])):
        flip = np.arange(len(legs_a)) % 2 == 1
        for first_left in (True, False):
            fwd = (~flip if first_left else flip)[:, None]
            variants.append((np.where(fwd, legs_a, legs_b), np.where(fwd, legs_b, legs_a)))
    return variants


def reversed_variant(v: int, n_legs: int) -> int:
    """Index of the variant flying variant v backwards (from its exit to its entry)."""
    from_first, left = v < 2, v % 2 == 0
    exit_left = left if n_legs % 2 == 0 else not left
    return (2 if from_first else 0) + (0 if exit_left else 1)
