"""Segmentation rendering: one id per cable, the target's cable excluded, K and pose, GL errors."""

from __future__ import annotations

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from bt_cable.sim.render import RenderError, SegmentationCamera
from bt_cable.sim.scene import SceneSpec

pytestmark = pytest.mark.sim

Scene = tuple[SceneSpec, mujoco.MjModel, mujoco.MjData]


@pytest.fixture(scope="module")
def overview(small_occupied: Scene) -> SegmentationCamera:
    _, model, _ = small_occupied
    cam = SegmentationCamera(model, "overview", 320, 240)
    yield cam
    cam.close()


def test_every_cable_has_its_own_id(small_occupied: Scene, overview: SegmentationCamera) -> None:
    spec, _, data = small_occupied
    frame = overview.render(data)
    assert frame.rgb is not None and frame.rgb.shape == (240, 320, 3)
    ids = set(np.unique(frame.cable_ids).tolist()) - {-1}
    assert ids == {c.flex_id for c in spec.cables}
    np.testing.assert_array_equal(frame.cable_mask, frame.cable_ids >= 0)
    # Cable pixels have the cable's colour in the RGB image.
    for cable in spec.cables[:3]:
        med = np.median(frame.rgb[frame.cable_ids == cable.flex_id].astype(float), axis=0)
        colour = np.array(cable.route.rgba[:3])
        assert np.linalg.norm(med / max(med.max(), 1.0) - colour / colour.max()) < 0.25


def test_target_cable_can_be_excluded(small_occupied: Scene,
                                      overview: SegmentationCamera) -> None:
    spec, _, data = small_occupied
    target = spec.target_cable_flex_id
    assert target is not None
    frame = overview.render(data, ignore_cable=target, rgb=False)
    assert frame.rgb is None and frame.ignore_mask is not None
    np.testing.assert_array_equal(frame.ignore_mask, frame.cable_ids == target)
    assert frame.ignore_mask.any()
    assert not (frame.occluding_mask & frame.ignore_mask).any()
    assert frame.occluding_mask.sum() == frame.cable_mask.sum() - frame.ignore_mask.sum()
    with pytest.raises(RenderError, match="flex id"):
        overview.render(data, ignore_cable=99)


def test_intrinsics_and_pose_project_a_port_onto_its_pixels(small_occupied: Scene) -> None:
    spec, model, data = small_occupied
    cam = SegmentationCamera(model, spec.camera, 424, 240)
    try:
        k = cam.intrinsics
        f = 120.0 / np.tan(np.radians(29.0))
        np.testing.assert_allclose(k, [[f, 0, 211.5], [0, f, 119.5], [0, 0, 1]])
        pose = cam.camera_pose(data)
        np.testing.assert_allclose(pose.rotation @ pose.rotation.T, np.eye(3), atol=1e-9)
        # The camera's +z (OpenCV) is the gripper tool axis.
        tool_z = data.site(spec.gripper.tcp_site).xmat.reshape(3, 3)[:, 2]
        np.testing.assert_allclose(pose.rotation[:, 2], tool_z, atol=1e-9)
    finally:
        cam.close()
    # Projection check on the overview camera: a cable's vertices land on its pixels.
    ov = SegmentationCamera(model, "overview", 320, 240)
    try:
        frame = ov.render(data, rgb=False)
        cable = spec.cables[1]
        adr = model.flex_vertadr[cable.flex_id]
        uv = ov.project(data, data.flexvert_xpos[adr + 5:adr + 10])
        hits = 0
        for u, v in np.round(uv).astype(int):
            if 0 <= v < 240 and 0 <= u < 320:
                win = frame.cable_ids[max(v - 1, 0):v + 2, max(u - 1, 0):u + 2]
                hits += int(np.any(win == cable.flex_id))
        assert hits >= 4
    finally:
        ov.close()


def test_bad_camera_and_size_are_rejected(small_occupied: Scene) -> None:
    _, model, _ = small_occupied
    with pytest.raises(RenderError, match="not in the model"):
        SegmentationCamera(model, "nope", 64, 48)
    with pytest.raises(RenderError, match="offscreen buffer"):
        SegmentationCamera(model, "overview", 4000, 48)


_SNIPPET = """
import numpy as np
from bt_cable.sim.render import GLContextError, SegmentationCamera
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><camera name="c"/></worldbody></mujoco>')
try:
    SegmentationCamera(m, "c", 32, 24)
except GLContextError as e:
    print("GLCONTEXTERROR:", e)
"""


@pytest.mark.parametrize("gl", ["bogus", "glfw"])
def test_missing_gl_context_gives_a_clear_error(gl: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["MUJOCO_GL"] = gl
    proc = subprocess.run([sys.executable, "-c", _SNIPPET], env=env, capture_output=True,
                          text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert "GLContextError" in out or "GLCONTEXTERROR" in out
    assert "MUJOCO_GL=egl" in out and "Mesa" in out


def test_depth_render_and_the_plug_boxes_agree_on_the_seated_plug(small_occupied: Scene
                                                                  ) -> None:
    """Depth along the optical axis, and `attached_plug_boxes` where the geoms are."""
    from bt_cable.perception.clearance import box_depth_map
    from bt_cable.sim.scene.switch import attached_plug_boxes

    spec, model, data = small_occupied
    mujoco.mj_forward(model, data)
    cam = SegmentationCamera(model, spec.eval_camera, 320, 240)
    try:
        frame = cam.render(data, rgb=False, depth=True)
        K, pose = cam.intrinsics, cam.camera_pose(data)
    finally:
        cam.close()
    assert frame.depth is not None and frame.depth.dtype == np.float32
    renderer = mujoco.Renderer(model, 240, 320)
    try:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=spec.eval_camera)
        seg = renderer.render()
    finally:
        renderer.close()
    expected = box_depth_map(spec.target_pose_world, attached_plug_boxes(0.0, margin=0.0), K,
                             pose, frame.depth.shape)
    stem = f"port{spec.target_port}"
    for part in ("module", "connector"):  # boxes in the scene too (the boot is a cylinder)
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{stem}_xcvr_{part}")
        seen = (seg[..., 0] == gid) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
        assert seen.sum() > 20, part
        # Off the silhouette's edges the rendered depth is the box's face (1 mm: z-buffer).
        inner = seen & np.roll(seen, 1, 0) & np.roll(seen, -1, 0) & np.roll(seen, 1, 1) \
            & np.roll(seen, -1, 1)
        assert np.median(np.abs(frame.depth[inner] - expected[inner])) < 1e-3, part
        assert np.all(np.isfinite(expected[inner])), part
