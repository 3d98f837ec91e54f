"""What the page costs a browser without a GPU (issue #5): simplified robot meshes, no shadows
unless a page asks for them.

A browser that renders in software answers a key only after the frame it is drawing; the UR
meshes (≈ 116 000 triangles) and the shadow pass made that frame ≈ 0.4 s here
(``docs/benchmarks.md``, *Browser app*). These tests check that the page draws the robot with
far fewer triangles in the same place and colours, and that shadows are off on a new page and
follow that page's own checkbox, through viser's websocket protocol.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
import trimesh
from viser import _messages

from teachapp.bench.silent_loss import FreezableProxy, ViserPeer
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.kinematics.visual import load_yourdfpy, robot_urdf
from teachapp.webapp.robot_model import VIEW_MIN_FACES, simplify_for_view
from teachapp.webapp.serve import TeachServer, start_teach_server


def _meshes(urdf: object) -> dict[str, trimesh.Trimesh]:
    return dict(urdf.scene.geometry)  # type: ignore[attr-defined]


def _drawn_color(mesh: trimesh.Trimesh) -> np.ndarray:
    """The base colour the page drew the original mesh in: its glTF material's
    ``baseColorFactor`` (the UR meshes that get simplified all have one)."""
    return np.asarray(mesh.visual.material.baseColorFactor, dtype=np.uint8)


def test_view_meshes_have_far_fewer_triangles_same_surface_and_colour() -> None:
    """Simplified, the robot keeps its shape: no holes (every point of the original surface is
    within 3 mm of the simplified one), no bulges (no simplified vertex more than 2.5 mm off
    the original), about the same area, and each mesh's colour."""
    desc = RobotDescription()
    original = _meshes(load_yourdfpy(robot_urdf(desc, mesh_uri="file")))
    simple = _meshes(simplify_for_view(load_yourdfpy(robot_urdf(desc, mesh_uri="file"))))
    assert simple.keys() == original.keys()
    n_before = sum(len(m.faces) for m in original.values())
    n_after = sum(len(m.faces) for m in simple.values())
    assert n_after < 0.4 * n_before, (n_before, n_after)
    area_before = sum(m.area for m in original.values())
    area_after = sum(m.area for m in simple.values())
    assert area_after == pytest.approx(area_before, rel=0.03)
    for name, before in original.items():
        after = simple[name]
        if len(before.faces) <= VIEW_MIN_FACES:
            # Small meshes are drawn as they are.
            np.testing.assert_array_equal(after.faces, before.faces)
            np.testing.assert_allclose(after.vertices, before.vertices)
            continue
        assert len(after.faces) < len(before.faces)
        # Metres, the meshes' own units. Holes: points sampled on the original surface.
        points, _ = trimesh.sample.sample_surface(before, 1500, seed=7)
        _, hole_m, _ = trimesh.proximity.closest_point(after, points)
        assert float(np.max(hole_m)) < 3e-3, (name, float(np.max(hole_m)))
        # Bulges: every vertex of the simplified mesh.
        _, bulge_m, _ = trimesh.proximity.closest_point(before, after.vertices)
        assert float(np.max(bulge_m)) < 2.5e-3, (name, float(np.max(bulge_m)))
        # One colour, the one the original is drawn in.
        colors = np.unique(after.visual.face_colors, axis=0)
        assert len(colors) == 1
        np.testing.assert_array_equal(colors[0], _drawn_color(before))


@pytest.fixture(scope="module")
def ts(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TeachServer]:
    server = start_teach_server(
        port=0, recordings_dir=tmp_path_factory.mktemp("recordings"), token=False
    )
    yield server
    server.close()


def _wait(cond: object, what: str, timeout_s: float = 10.0) -> None:
    t_end = time.monotonic() + timeout_s
    while not cond():  # type: ignore[operator]
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        time.sleep(0.01)


def test_shadows_are_off_on_a_new_page_and_follow_that_pages_checkbox(ts: TeachServer) -> None:
    proxy = FreezableProxy(ts.server.get_port())
    proxy.start()  # only its event loop serves the two clients
    before = set(ts.server.get_clients())
    keep = frozenset({"EnableLightsMessage"})
    first = ViserPeer(proxy.loop, ts.server.get_port(), keep=keep)
    second = ViserPeer(proxy.loop, ts.server.get_port(), keep=keep)
    try:
        first.connect()
        _wait(lambda: len(set(ts.server.get_clients()) - before) == 1, "the first client")
        (cid,) = set(ts.server.get_clients()) - before
        second.connect()
        _wait(lambda: len(set(ts.server.get_clients()) - before) == 2, "the second client")
        for peer in (first, second):
            _wait(lambda peer=peer: peer.kept, "the light settings")
            assert peer.kept[-1]["cast_shadow"] is False
        _wait(lambda: cid in ts.app._panels, "the first client's panels")
        checkbox = ts.app._panels[cid].shadows
        n_second = len(second.kept)
        first.send(_messages.GuiUpdateMessage(checkbox._impl.uuid, {"value": True}))
        _wait(lambda: first.kept[-1]["cast_shadow"] is True, "shadows on the first page")
        time.sleep(0.2)  # what the other page would have been sent by now
        assert len(second.kept) == n_second, "the second page's shadows changed too"
        first.send(_messages.GuiUpdateMessage(checkbox._impl.uuid, {"value": False}))
        _wait(lambda: first.kept[-1]["cast_shadow"] is False, "shadows off again")
    finally:
        first.close()
        second.close()
        proxy.close()
