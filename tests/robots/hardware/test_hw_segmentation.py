"""Cable segmentation calibrated on labelled images; the RealSense camera around it."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from device_fixtures import fake_realsense, render_labelled_frames

from bt_cable.perception.clearance import occlusion_fraction
from bt_cable.perception.segmentation import (
    CableSegmenter,
    SegmentationCalibration,
    SegmentationError,
    fit_calibration,
    mask_iou,
    postprocess,
)
from bt_cable.robots.hardware.realsense import (
    CameraError,
    RealSenseCamera,
    RealSenseConfig,
    import_realsense,
)
from bt_cable.robots.interface import Clock
from bt_cable.robots.pose import Pose

CABLE_RGB = ((0, 190, 205), (240, 215, 25), (240, 115, 25))


def _synthetic(seed: int, shape: tuple[int, int] = (120, 160)) -> tuple[np.ndarray, np.ndarray]:
    """A dark noisy panel with grey cages and a few thick coloured cables across it."""
    rng = np.random.default_rng(seed)
    image = np.clip(rng.normal(45, 6, (*shape, 3)), 0, 255).astype(np.uint8)
    for _ in range(4):
        x, y = rng.integers(0, shape[1] - 20), rng.integers(0, shape[0] - 12)
        cv2.rectangle(image, (int(x), int(y)), (int(x) + 18, int(y) + 10), (140, 142, 148), -1)
    mask = np.zeros(shape, np.uint8)
    for colour in CABLE_RGB:
        p0 = (0, int(rng.integers(0, shape[0])))
        p1 = (shape[1] - 1, int(rng.integers(0, shape[0])))
        cv2.line(image, p0, p1, colour, 5)
        cv2.line(mask, p0, p1, 1, 5)
    return image, mask.astype(bool)


def test_fitted_model_segments_a_new_synthetic_image(tmp_path: Path) -> None:
    train = [_synthetic(s) for s in (0, 1, 2)]
    cal = fit_calibration([i for i, _ in train], [m for _, m in train], cable_clusters=3,
                          background_clusters=4)
    assert cal.fit_report["mean_iou"] > 0.9
    image, truth = _synthetic(7)
    segmenter = CableSegmenter(cal)
    assert mask_iou(segmenter.segment(image), truth) > 0.9
    # Save / load gives the same model and the same mask.
    path = tmp_path / "seg.yaml"
    cal.save(path)
    loaded = SegmentationCalibration.load(path)
    assert loaded == cal
    np.testing.assert_array_equal(CableSegmenter(loaded).segment(image),
                                  segmenter.segment(image))


def test_postprocess_removes_small_blobs_and_iou_edge_cases() -> None:
    mask = np.zeros((20, 20), bool)
    mask[2:4, 2:4] = True  # 4 px
    mask[10:18, 10:18] = True  # 64 px
    kept = postprocess(mask, 0, 0, min_area=10)
    assert kept.sum() == 64 and not kept[2, 2]
    assert mask_iou(np.zeros((3, 3), bool), np.zeros((3, 3), bool)) == 1.0
    with pytest.raises(SegmentationError, match="differ in shape"):
        mask_iou(np.zeros((3, 3)), np.zeros((3, 4)))


def test_bad_input_is_reported(tmp_path: Path) -> None:
    image, _ = _synthetic(0)
    with pytest.raises(SegmentationError, match="no cable pixels"):
        fit_calibration([image], [np.zeros(image.shape[:2], bool)])
    with pytest.raises(SegmentationError, match="HxWx3 uint8"):
        CableSegmenter(SegmentationCalibration(((50.0, 0.0, 0.0),), ())).segment(
            np.zeros((4, 4), np.uint8))
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\ncable_centres_lab: [[50, 0, 0]]\nthreshold: 3\n")
    with pytest.raises(SegmentationError, match=r"bad\.yaml: unknown key\(s\) threshold"):
        SegmentationCalibration.load(bad)
    with pytest.raises(SegmentationError, match="cannot read segmentation calibration"):
        SegmentationCalibration.load(tmp_path / "missing.yaml")


@pytest.fixture(scope="module")
def sim_frames(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    """Labelled frames of small sim scenes: RGB, ground-truth mask, clearance region."""
    return render_labelled_frames(tmp_path_factory.mktemp("frames") / "frames.npz")


@pytest.mark.sim
def test_calibrated_on_sim_renders_matches_ground_truth(
        sim_frames: list[dict[str, Any]], capsys: pytest.CaptureFixture[str]) -> None:
    train = [f for f in sim_frames if f["seed"] in (0, 1)]
    test = [f for f in sim_frames if f["seed"] in (2, 3)]
    cal = fit_calibration([f["rgb"] for f in train], [f["mask"] for f in train])
    segmenter = CableSegmenter(cal)
    lines = [f"fit: {cal.fit_report}"]
    for f in test:
        predicted = segmenter.segment(f["rgb"])
        iou = mask_iou(predicted, f["mask"])
        line = f"seed {f['seed']} {f['camera']}: IoU {iou:.3f}"
        assert iou > 0.7, line
        if f["region"] is not None:
            truth = occlusion_fraction(f["mask"], f["region"])
            seen = occlusion_fraction(predicted, f["region"])
            line += f", occlusion {seen:.4f} vs ground truth {truth:.4f}"
            assert abs(seen - truth) < 0.1, line
        lines.append(line)
    with capsys.disabled():
        print("\n" + "\n".join(lines))


class _FakeClock(Clock):
    def now(self) -> float:
        return 12.5


def test_realsense_camera_builds_frames_from_the_device() -> None:
    image, truth = _synthetic(3, (240, 320))
    cal = fit_calibration([image], [truth], cable_clusters=3, background_clusters=4)
    T_tool_camera = Pose.from_translation([0.0, 0.05, 0.02])
    rs = fake_realsense(image)
    camera = RealSenseCamera(RealSenseConfig(serial="123", width=320, height=240,
                                             T_tool_camera=T_tool_camera),
                             CableSegmenter(cal), lambda: Pose.from_translation([1, 2, 3]),
                             _FakeClock(), realsense=rs)
    with pytest.raises(CameraError, match="not started"):
        camera.capture()
    camera.start()
    frame = camera.capture()
    np.testing.assert_allclose(frame.intrinsics, [[400, 0, 159.5], [0, 401, 119.5], [0, 0, 1]])
    np.testing.assert_allclose(frame.camera_pose.translation, [1.0, 2.05, 3.02])
    assert frame.timestamp == 12.5 and frame.ignore_mask is None
    assert mask_iou(frame.cable_mask, truth) > 0.9
    assert camera.distortion[0] == 0.1
    camera.close()
    assert rs.pipeline.stopped


def _depth_camera(rs: Any, **config: Any) -> RealSenseCamera:
    image, truth = _synthetic(3, (240, 320))
    cal = fit_calibration([image], [truth], cable_clusters=3, background_clusters=4)
    return RealSenseCamera(RealSenseConfig(serial="123", width=320, height=240, **config),
                           CableSegmenter(cal), lambda: Pose.identity(), _FakeClock(),
                           realsense=rs)


def test_realsense_depth_is_aligned_to_colour_in_metres() -> None:
    """The D405's depth stream at the colour stream's size and rate, aligned to colour,
    in metres (raw z16 units x the sensor's depth scale), 0 readings unknown (NaN)."""
    image = np.zeros((240, 320, 3), np.uint8)
    raw = np.tile(np.arange(320, dtype=np.uint16) + 700, (240, 1))  # 7.0..10.19 cm
    raw[:20, :] = 0  # no depth there
    rs = fake_realsense(image, depth=raw, depth_scale=1e-4)
    camera = _depth_camera(rs)
    camera.start()
    assert rs.aligned_to == ["color"]  # depth onto the colour image, not colour onto depth
    calls = rs.configs[0].calls
    assert ("stream", "color", 320, 240, "rgb8", 30) in calls
    assert ("stream", "depth", 320, 240, "z16", 30) in calls
    assert camera.depth_scale == pytest.approx(1e-4)
    frame = camera.capture()
    assert frame.depth is not None
    assert frame.depth.shape == frame.rgb.shape[:2] == frame.cable_mask.shape
    assert frame.depth.dtype == np.float32
    assert np.isnan(frame.depth[:20]).all() and np.isfinite(frame.depth[20:]).all()
    np.testing.assert_allclose(frame.depth[20:], raw[20:] * 1e-4, rtol=1e-6)
    assert frame.depth[100, 0] == pytest.approx(0.07) and frame.depth[100, 319] == \
        pytest.approx(0.1019)
    np.testing.assert_allclose(frame.intrinsics[0, 2], 159.5)  # colour intrinsics
    camera.close()
    assert rs.pipeline.stopped


def test_realsense_depth_off_streams_colour_only() -> None:
    rs = fake_realsense(np.zeros((240, 320, 3), np.uint8))
    camera = _depth_camera(rs, depth=False)
    camera.start()
    frame = camera.capture()
    assert frame.depth is None and camera.depth_scale is None and rs.aligned_to == []
    assert not any(c[:2] == ("stream", "depth") for c in rs.configs[0].calls)


def test_realsense_depth_errors_name_the_serial() -> None:
    image = np.zeros((240, 320, 3), np.uint8)
    camera = _depth_camera(fake_realsense(image, fail_depth_start=True))
    with pytest.raises(CameraError, match=r"cannot start RealSense 123 colour and depth "
                       r"streams 320x240 at 30 Hz: Couldn't resolve requests.*"
                       r"camera\.depth: false"):
        camera.start()
    rs = fake_realsense(image, depth_scale=0.0)
    with pytest.raises(CameraError, match=r"RealSense 123: depth scale 0\.0 m per unit"):
        _depth_camera(rs).start()
    assert rs.pipeline.stopped  # not left streaming
    rs = fake_realsense(image)
    camera = _depth_camera(rs, timeout=0.25)
    camera.start()
    rs.aligned_frameset.get_depth_frame = lambda: None
    with pytest.raises(CameraError, match=r"RealSense 123: frame set without a depth frame"):
        camera.capture()

    def late(timeout_ms: int) -> Any:
        raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")

    camera._pipeline.wait_for_frames = late
    with pytest.raises(CameraError, match=r"RealSense 123: no frame within 0\.25 s: Frame "
                       r"didn't arrive within 250"):
        camera.capture()


def test_missing_pyrealsense2_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # import raises ImportError
    with pytest.raises(CameraError, match=r"pip install 'bt-cable\[realsense\]'"):
        import_realsense()


def test_calibration_tool_fits_labelled_pngs(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from bt_cable.perception.segmentation import main

    args = []
    for seed in (0, 1):
        image, mask = _synthetic(seed)
        rgb_path, mask_path = tmp_path / f"{seed}_rgb.png", tmp_path / f"{seed}_mask.png"
        cv2.imwrite(str(rgb_path), image[:, :, ::-1])
        cv2.imwrite(str(mask_path), mask.astype(np.uint8) * 255)
        args += ["--pair", str(rgb_path), str(mask_path)]
    out = tmp_path / "seg.yaml"
    assert main([str(out), *args, "--cable-clusters", "3", "--background-clusters", "4"]) == 0
    assert "mean IoU" in capsys.readouterr().out
    image, truth = _synthetic(5)
    assert mask_iou(CableSegmenter(SegmentationCalibration.load(out)).segment(image),
                    truth) > 0.9
    assert main([str(out), "--pair", str(tmp_path / "none.png"), str(tmp_path / "x.png")]) == 2
    assert "cannot read" in capsys.readouterr().err
