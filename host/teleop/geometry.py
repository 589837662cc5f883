"""The handles' geometry: every face's centre, outward normal, polygon and in-plane axes,
and which faces carry which ArUco tag (read from handles.toml, built here).

The handle frame: origin at the polyhedron's centre, z up, away from the grip mounted on
the bottom (-z) face. Lengths are in m in the API (the TOML file says mm).
A tag's corners follow ArUco's order (top-left, top-right, bottom-right, bottom-left as
seen from outside), with the tag's x along the face's x axis and its y along the face's y.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HANDLES_FILE = Path(__file__).with_name("handles.toml")
MARKER_CELLS = 6  # a 4x4 ArUco tag: 4 data cells and one black border cell on each side
MOUNT_NORMAL = (0.0, 0.0, -1.0)  # the face the grip is mounted on carries no tag
# A tag's corners in its own frame, in units of half its side, in ArUco's corner order.
TAG_CORNER_SIGNS = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])


@dataclass(frozen=True)
class Face:
    normal: np.ndarray  # (3,) unit, outward, handle frame
    centre: np.ndarray  # (3,) m
    polygon: np.ndarray  # (k, 3) m, counter-clockwise seen from outside
    x_axis: np.ndarray  # (3,) along the polygon's first edge
    y_axis: np.ndarray  # (3,) normal x x_axis
    edge_m: float
    tag_id: int | None  # None: a triangle, or the grip's face
    tag_size_m: float  # side of the tag's black square; 0 without a tag

    def tag_corners(self) -> np.ndarray:
        """(4, 3) the tag's corners in the handle frame, ArUco's order."""
        half = self.tag_size_m / 2.0
        return self.in_plane(TAG_CORNER_SIGNS * half)

    def tile_corners(self) -> np.ndarray:
        """(4, 3) the square face's corners in the tag's order (the printed tile)."""
        return self.in_plane(TAG_CORNER_SIGNS * (self.edge_m / 2.0))

    def in_plane(self, uv: np.ndarray) -> np.ndarray:
        return self.centre + uv[:, :1] * self.x_axis + uv[:, 1:2] * self.y_axis


@dataclass(frozen=True)
class HandleModel:
    name: str
    shape: str
    dictionary: str  # a cv2.aruco predefined dictionary name, e.g. DICT_4X4_50
    faces: tuple[Face, ...]

    @property
    def tagged(self) -> dict[int, Face]:
        return {f.tag_id: f for f in self.faces if f.tag_id is not None}

    @property
    def tag_ids(self) -> list[int]:
        return sorted(self.tagged)

    @property
    def tag_size_m(self) -> float:
        return next(iter(self.tagged.values())).tag_size_m

    def object_points(self, ids: list[int]) -> np.ndarray:
        """(4 * len(ids), 3) the corners of these tags, one tag after another."""
        return np.concatenate([self.tagged[i].tag_corners() for i in ids]).astype(np.float64)


def _rhombicuboctahedron(edge: float) -> tuple[np.ndarray, list[np.ndarray]]:
    long = 1.0 + np.sqrt(2.0)
    vertices = {
        tuple(s * v for s, v in zip(signs, perm, strict=True))
        for perm in set(itertools.permutations((1.0, 1.0, long)))
        for signs in itertools.product((-1.0, 1.0), repeat=3)
    }
    axes = [np.eye(3)[i] * s for i in range(3) for s in (1.0, -1.0)]
    edges = [
        np.array(v) / np.sqrt(2.0)
        for v in {p for s in itertools.product((-1.0, 1.0), repeat=2)
                  for p in set(itertools.permutations((s[0], s[1], 0.0)))}
    ]  # fmt: skip
    corners = [np.array(s) / np.sqrt(3.0) for s in itertools.product((-1.0, 1.0), repeat=3)]
    return np.array(sorted(vertices)) * edge / 2.0, axes + sorted(edges, key=tuple) + corners


def _cube(edge: float) -> tuple[np.ndarray, list[np.ndarray]]:
    vertices = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) * edge / 2.0
    return vertices, [np.eye(3)[i] * s for i in range(3) for s in (1.0, -1.0)]


SHAPES = {"rhombicuboctahedron": _rhombicuboctahedron, "cube": _cube}


def _face(vertices: np.ndarray, normal: np.ndarray, edge: float) -> tuple:
    """The polygon of the vertices farthest along `normal`, counter-clockwise about it."""
    heights = vertices @ normal
    polygon = vertices[heights > heights.max() - 1e-9 * edge]
    centre = polygon.mean(axis=0)
    ref = polygon[0] - centre
    angles = np.arctan2(np.cross(ref, polygon - centre) @ normal, (polygon - centre) @ ref)
    polygon = polygon[np.argsort(angles)]
    x_axis = polygon[1] - polygon[0]
    x_axis /= np.linalg.norm(x_axis)
    return centre, polygon, x_axis, np.cross(normal, x_axis)


def build_handle(
    name: str, shape: str, edge_m: float, first_id: int, dictionary: str, margin_cells: int
) -> HandleModel:
    """Every face of the shape; one tag per square face except the grip's face."""
    vertices, normals = SHAPES[shape](edge_m)
    tag_size = edge_m * MARKER_CELLS / (MARKER_CELLS + 2 * margin_cells)
    faces, next_id = [], first_id
    for normal in normals:
        centre, polygon, x_axis, y_axis = _face(vertices, normal, edge_m)
        carries_tag = len(polygon) == 4 and not np.allclose(normal, MOUNT_NORMAL)
        tag_id = next_id if carries_tag else None
        size = tag_size if carries_tag else 0.0
        faces.append(Face(normal, centre, polygon, x_axis, y_axis, edge_m, tag_id, size))
        next_id += carries_tag
    return HandleModel(name, shape, dictionary, tuple(faces))


def handle_names() -> list[str]:
    with HANDLES_FILE.open("rb") as f:
        return [k for k, v in tomllib.load(f).items() if isinstance(v, dict)]


def load_handle(name: str, first_id: int | None = None) -> HandleModel:
    """A handle of handles.toml (`handle26`, `handle6`); `first_id` renumbers its tags
    (a second handle of the same shape needs ids of its own)."""
    with HANDLES_FILE.open("rb") as f:
        table = tomllib.load(f)
    spec = table.get(name)
    if not isinstance(spec, dict):
        raise KeyError(f"unknown handle {name!r} (known: {', '.join(handle_names())})")
    return build_handle(
        name,
        spec["shape"],
        spec["edge_mm"] / 1000.0,
        spec["first_id"] if first_id is None else first_id,
        table["dictionary"],
        table["margin_cells"],
    )
