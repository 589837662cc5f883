"""The handles' geometry and the printable tag sheet (true scale, decodable tags)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from aharobot.teleop.geometry import MARKER_CELLS, MOUNT_NORMAL, handle_names, load_handle
from aharobot.teleop.layout import SCALE_BAR_MM, layout_svg

cv2 = pytest.importorskip("cv2")
SVG = "{http://www.w3.org/2000/svg}"


@pytest.mark.parametrize(("name", "faces", "squares", "tags"),
                         [("handle26", 26, 18, 17), ("handle6", 6, 6, 5)])  # fmt: skip
def test_faces_and_tags(name: str, faces: int, squares: int, tags: int) -> None:
    model = load_handle(name)
    assert len(model.faces) == faces
    assert sum(len(f.polygon) == 4 for f in model.faces) == squares
    assert len(model.tag_ids) == tags == len(set(model.tag_ids))
    for face in model.faces:
        assert np.linalg.norm(face.normal) == pytest.approx(1.0)
        assert face.centre @ face.normal > 0  # outward
        np.testing.assert_allclose((face.polygon - face.centre) @ face.normal, 0.0, atol=1e-12)
        sides = np.linalg.norm(np.roll(face.polygon, -1, axis=0) - face.polygon, axis=1)
        np.testing.assert_allclose(sides, face.edge_m)  # every edge of the solid is equal
    mount = [f for f in model.faces if np.allclose(f.normal, MOUNT_NORMAL)]
    assert len(mount) == 1 and mount[0].tag_id is None


def test_tags_sit_inside_their_faces_with_a_one_cell_margin() -> None:
    model = load_handle("handle26")
    for face in model.tagged.values():
        corners = face.tag_corners()
        np.testing.assert_allclose((corners - face.centre) @ face.normal, 0.0, atol=1e-12)
        side = np.linalg.norm(corners[1] - corners[0])
        assert side == pytest.approx(face.tag_size_m)
        margin = (face.edge_m - side) / 2
        assert margin == pytest.approx(side / MARKER_CELLS)
        # ArUco's corner order: top-left, top-right, bottom-right, bottom-left from outside,
        # so (c1 - c0) x (c2 - c1) points into the handle.
        assert np.cross(corners[1] - corners[0], corners[2] - corners[1]) @ face.normal < 0


def test_first_id_renumbers_a_second_handle() -> None:
    assert load_handle("handle26", first_id=17).tag_ids == list(range(17, 34))
    assert set(handle_names()) == {"handle26", "handle6"}
    with pytest.raises(KeyError, match="unknown handle"):
        load_handle("handle7")


@pytest.mark.parametrize("name", ["handle26", "handle6"])
def test_svg_is_true_scale_and_its_tags_decode(name: str) -> None:
    model = load_handle(name)
    root = ET.fromstring(layout_svg(model))
    width, height = (float(root.get(k).removesuffix("mm")) for k in ("width", "height"))
    assert root.get("width").endswith("mm") and root.get("height").endswith("mm")
    assert [float(v) for v in root.get("viewBox").split()] == [0.0, 0.0, width, height]
    face = model.tagged[model.tag_ids[0]]
    edge_mm, tag_mm = face.edge_m * 1000, face.tag_size_m * 1000
    rects = list(root.iter(f"{SVG}rect"))
    cuts = [r for r in rects if r.get("class") == "cut"]
    cells = [r for r in rects if r.get("class") == "cell"]
    assert len(cuts) == len(model.tag_ids)
    for cut in cuts:
        assert float(cut.get("width")) == pytest.approx(edge_mm)
        assert float(cut.get("height")) == pytest.approx(edge_mm)
    for cell in cells:
        assert float(cell.get("width")) == pytest.approx(tag_mm / MARKER_CELLS, abs=1e-4)
    (bar,) = [r for r in rects if r.get("class") == "scale"]
    assert float(bar.get("width")) == SCALE_BAR_MM
    # Paint the cells at 8 px/mm: the tags decode to the handle's ids at the tag's size.
    px_per_mm = 8
    sheet = np.full((int(height * px_per_mm), int(width * px_per_mm)), 255, np.uint8)
    for cell in cells:
        x, y, w = (round(float(cell.get(k)) * px_per_mm) for k in ("x", "y", "width"))
        sheet[y : y + w + 1, x : x + w + 1] = 0
    aruco = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, model.dictionary))
    corners, ids, _ = cv2.aruco.ArucoDetector(aruco).detectMarkers(sheet)
    assert ids is not None and sorted(ids.ravel().tolist()) == model.tag_ids
    for c in corners:
        side = np.linalg.norm(c[0, 1] - c[0, 0])
        assert side == pytest.approx(tag_mm * px_per_mm, abs=2.0)


@pytest.mark.parametrize(("name", "at_least"), [("handle26", 3), ("handle6", 1)])
def test_tags_within_60_degrees_of_any_view_from_above_the_grip(name, at_least) -> None:
    normals = np.array([f.normal for f in load_handle(name).tagged.values()])
    views = np.random.default_rng(0).normal(size=(5000, 3))
    views /= np.linalg.norm(views, axis=1, keepdims=True)
    views = views[views[:, 2] >= 0.0]
    facing = ((views @ normals.T) > np.cos(np.radians(60.0))).sum(axis=1)
    assert facing.min() == at_least
