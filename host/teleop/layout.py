"""A printable sheet of a handle's tags: one square tile per tagged face at true size
(1 SVG unit = 1 mm), the tag's black cells in a white margin, a cut line on the face's
outline, the tag id under each tile, and a 50 mm scale bar to check the print scale
(print at 100 %, "actual size")."""

from __future__ import annotations

import numpy as np

from .geometry import MARKER_CELLS, HandleModel

GAP_MM = 6.0  # between tiles: room for the id label and the scissors
PAGE_MARGIN_MM = 10.0
SCALE_BAR_MM = 50.0
CUT_STROKE_MM = 0.2
PAGE_WIDTH_MM = 210.0  # A4 portrait: the default number of columns fits its width


def marker_cells(dictionary: str, tag_id: int) -> np.ndarray:
    """(6, 6) bool, True where the tag is black (border included)."""
    import cv2

    aruco = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    return cv2.aruco.generateImageMarker(aruco, tag_id, MARKER_CELLS) < 128


def layout_svg(model: HandleModel, columns: int | None = None) -> str:
    ids = model.tag_ids
    face = model.tagged[ids[0]]
    edge, tag = face.edge_m * 1000.0, face.tag_size_m * 1000.0
    cell, inset = tag / MARKER_CELLS, (edge - tag) / 2.0
    fit = int((PAGE_WIDTH_MM - 2 * PAGE_MARGIN_MM + GAP_MM) // (edge + GAP_MM))
    columns = columns or max(1, min(len(ids), fit))
    rows = -(-len(ids) // columns)
    pitch = edge + GAP_MM
    width = 2 * PAGE_MARGIN_MM + columns * pitch - GAP_MM
    height = 2 * PAGE_MARGIN_MM + rows * pitch + SCALE_BAR_MM / 5
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.3f}mm" height="{height:.3f}mm" '
        f'viewBox="0 0 {width:.3f} {height:.3f}">',
        f"<title>{model.name}: {len(ids)} tags {model.dictionary}, face {edge:.2f} mm, "
        f"tag {tag:.2f} mm</title>",
        '<rect x="0" y="0" width="100%" height="100%" fill="white"/>',
    ]
    for k, tag_id in enumerate(ids):
        x0 = PAGE_MARGIN_MM + (k % columns) * pitch
        y0 = PAGE_MARGIN_MM + (k // columns) * pitch
        parts.append(f'<g class="tile" id="tag{tag_id}">')
        for r, c in zip(*np.nonzero(marker_cells(model.dictionary, tag_id)), strict=True):
            parts.append(f'<rect class="cell" x="{x0 + inset + c * cell:.4f}" '
                         f'y="{y0 + inset + r * cell:.4f}" width="{cell:.4f}" '
                         f'height="{cell:.4f}" fill="black"/>')  # fmt: skip
        parts.append(f'<rect class="cut" x="{x0:.4f}" y="{y0:.4f}" width="{edge:.4f}" '
                     f'height="{edge:.4f}" fill="none" stroke="grey" '
                     f'stroke-width="{CUT_STROKE_MM}" stroke-dasharray="1 1"/>')  # fmt: skip
        parts.append(f'<text x="{x0 + edge / 2:.3f}" y="{y0 + edge + GAP_MM * 0.7:.3f}" '
                     f'font-size="3" text-anchor="middle" font-family="sans-serif">'
                     f"{tag_id}</text></g>")  # fmt: skip
    bar_y = height - PAGE_MARGIN_MM
    parts.append(f'<rect class="scale" x="{PAGE_MARGIN_MM}" y="{bar_y:.3f}" '
                 f'width="{SCALE_BAR_MM}" height="1" fill="black"/>')  # fmt: skip
    parts.append(f'<text x="{PAGE_MARGIN_MM}" y="{bar_y + 5:.3f}" font-size="3" '
                 f'font-family="sans-serif">{SCALE_BAR_MM:g} mm: check the print scale'
                 "</text>")  # fmt: skip
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
