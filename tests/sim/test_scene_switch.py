"""The switch panel: port layout at datasheet pitch, port frames, numbering."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bt_cable.sim.scene import SceneSpec
from bt_cable.sim.scene.errors import SceneConfigError
from bt_cable.sim.scene.switch import SwitchLayout, switch_spec
from bt_cable.task import N_COLS, PORT_PITCH_X, PORT_PITCH_Y, TaskError, port_number, port_position


def _site_frame(model: mujoco.MjModel, data: mujoco.MjData, name: str):
    sid = model.site(name).id
    return data.site_xpos[sid].copy(), data.site_xmat[sid].reshape(3, 3).copy()


def test_port_sites_are_at_the_panel_pitch(small_occupied: tuple[SceneSpec, mujoco.MjModel,
                                                                   mujoco.MjData]) -> None:
    spec, model, data = small_occupied
    layout = spec.layout
    for row in (0, 1):
        xs = [_site_frame(model, data, layout.port(port_number(row, c)).site)[0]
              for c in range(N_COLS)]
        steps = np.diff(np.array(xs), axis=0)
        # Left to right as seen from the robots is world -y.
        np.testing.assert_allclose(steps, np.tile([0.0, -PORT_PITCH_X, 0.0], (N_COLS - 1, 1)),
                                   atol=1e-9)
    top, _ = _site_frame(model, data, layout.port(port_number(0, 5)).site)
    bottom, _ = _site_frame(model, data, layout.port(port_number(1, 5)).site)
    np.testing.assert_allclose(top - bottom, [0.0, 0.0, PORT_PITCH_Y], atol=1e-9)


def test_port_frame_points_into_the_switch(small_occupied: tuple[SceneSpec, mujoco.MjModel,
                                                                 mujoco.MjData]) -> None:
    spec, model, data = small_occupied
    pos, rot = _site_frame(model, data, spec.target_site)
    np.testing.assert_allclose(rot[:, 2], [1.0, 0.0, 0.0], atol=1e-9)  # into the switch
    np.testing.assert_allclose(rot[:, 0], [0.0, -1.0, 0.0], atol=1e-9)  # right, from robot
    np.testing.assert_allclose(rot[:, 1], [0.0, 0.0, -1.0], atol=1e-9)  # down
    np.testing.assert_allclose(pos, spec.target_pose_world.translation, atol=1e-9)
    np.testing.assert_allclose(rot, spec.target_pose_world.rotation, atol=1e-9)
    # The opening centre is on the face plane, in front of the cage end stop.
    face_x = spec.layout.face_center_world[0]
    assert pos[0] == pytest.approx(face_x)


def test_port_opening_is_free_and_walled(small_occupied: tuple[SceneSpec, mujoco.MjModel,
                                                               mujoco.MjData]) -> None:
    spec, model, data = small_occupied
    empty = next(p for p in spec.layout.ports if p.number not in spec.occupied_ports)
    pos, rot = _site_frame(model, data, empty.site)
    geomid = np.zeros(1, dtype=np.int32)
    # A ray along the port axis travels the recess depth before hitting the end stop.
    dist = mujoco.mj_ray(model, data, pos - 0.01 * rot[:, 2], rot[:, 2], None, 1, -1, geomid)
    assert dist == pytest.approx(0.01 + 0.0524, abs=1e-6)
    assert model.geom(int(geomid[0])).name == "switch_body"
    # Sideways from inside the recess, the walls are half the opening away.
    inside = pos + 0.02 * rot[:, 2]
    dist = mujoco.mj_ray(model, data, inside, rot[:, 0], None, 1, -1, geomid)
    assert dist == pytest.approx(0.5 * 0.01875, abs=1e-6)
    assert model.geom(int(geomid[0])).name == f"{empty.name}_wall_right"


def test_numbering_round_trips_and_rejects_bad_ports() -> None:
    assert port_number(0, 0) == 1 and port_number(1, 0) == 2 and port_number(0, 7) == 15
    for n in range(1, 33):
        assert port_number(*port_position(n)) == n
    with pytest.raises(TaskError, match=r"1\.\.32"):
        port_position(33)
    with pytest.raises(TaskError, match="row"):
        port_number(2, 0)
    with pytest.raises(TaskError):
        switch_spec(SwitchLayout.at((0.7, 0.0, 0.3)), [0])


def test_transceivers_only_in_occupied_ports(small_occupied: tuple[SceneSpec, mujoco.MjModel,
                                                                   mujoco.MjData]) -> None:
    spec, model, _ = small_occupied
    for port in spec.layout.ports:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, port.transceiver_body)
        assert (bid >= 0) == (port.number in spec.occupied_ports)


def test_attached_plug_boxes_follow_the_cable_and_reject_bad_sizes() -> None:
    from bt_cable.sim.scene.switch import CABLE_START_OFFSET, attached_plug_boxes

    short, long = attached_plug_boxes(0.0, margin=0.0), attached_plug_boxes(0.03, margin=0.0)
    assert max(b.hi[2] for b in short) == 0.0  # nothing behind the face
    # The boot's box ends where the cable starts (2 mm clear of it), or 3 cm further.
    assert short[-1].lo[2] == pytest.approx(-(CABLE_START_OFFSET - 0.002))
    assert long[-1].lo[2] == pytest.approx(-(CABLE_START_OFFSET + 0.028))
    assert short[:-1] == long[:-1]  # module, connector and tab do not change
    with pytest.raises(SceneConfigError, match="straight_cable"):
        attached_plug_boxes(-0.01)
