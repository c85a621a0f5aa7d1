"""Cable segmentation of RGB images by colour distance in CIE Lab, calibrated from labelled masks.

The model is a set of cable colour centres and background colour centres in Lab (found
by k-means on the pixels of a few labelled images). A pixel is cable when its nearest
cable centre is nearer than its nearest background centre and within `max_distance`;
a morphological opening and closing and a minimum blob area then remove speckle. The
resulting mask feeds the same clearance metric as the sim's ground-truth segmentation
(`perception.clearance.occlusion_fraction`).

`fit_calibration` chooses the centres and the post-processing that maximise the mean
IoU on the labelled images; a `SegmentationCalibration` is saved to and loaded from a
small YAML file, so that a calibration made once at the cell is reused by every run.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import yaml

from bt_cable.errors import BtCableError

RgbImage = npt.NDArray[np.uint8]
BoolImage = npt.NDArray[np.bool_]

#: Version of the calibration file format.
CALIBRATION_VERSION = 1

#: Distances tried by `fit_calibration` [Lab units].
DISTANCE_GRID = (8.0, 12.0, 16.0, 20.0, 25.0, 30.0, 40.0, 55.0, 75.0)

#: Opening / closing kernel sizes tried by `fit_calibration` [px] (0: none).
KERNEL_GRID = (0, 3)


class SegmentationError(BtCableError):
    """Bad images, masks or calibration data (the message names the file or the shape)."""


def _lab(rgb: RgbImage) -> npt.NDArray[np.float32]:
    image = np.asarray(rgb)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise SegmentationError(f"expected an HxWx3 uint8 RGB image, got shape {image.shape} "
                                f"dtype {image.dtype}")
    lab = cv2.cvtColor(image.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    return np.asarray(lab, dtype=np.float32)


@dataclass(frozen=True)
class SegmentationCalibration:
    """The colour model and post-processing of `CableSegmenter`.

    Attributes:
        cable_centres: Lab colours of cables (L 0..100, a and b about -128..127).
        background_centres: Lab colours of everything else.
        max_distance: Largest Lab distance from a cable centre that can be cable.
        open_kernel: Side of the opening's square kernel [px] (0: no opening).
        close_kernel: Side of the closing's square kernel [px] (0: no closing).
        min_area: Smallest connected cable blob kept [px].
        fit_report: How it was fitted (IoU per training image...), for the record.
    """

    cable_centres: tuple[tuple[float, float, float], ...]
    background_centres: tuple[tuple[float, float, float], ...]
    max_distance: float = 25.0
    open_kernel: int = 0
    close_kernel: int = 3
    min_area: int = 0
    fit_report: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not self.cable_centres:
            raise SegmentationError("a segmentation calibration needs at least one cable "
                                    "colour centre")
        for name in ("cable_centres", "background_centres"):
            centres = np.asarray(getattr(self, name), dtype=float).reshape(-1, 3) \
                if getattr(self, name) else np.zeros((0, 3))
            if not np.all(np.isfinite(centres)):
                raise SegmentationError(f"{name} must be finite Lab triples")
            object.__setattr__(self, name, tuple(tuple(float(v) for v in c) for c in centres))
        if not self.max_distance > 0:
            raise SegmentationError(f"max_distance must be > 0, got {self.max_distance}")
        for name in ("open_kernel", "close_kernel", "min_area"):
            if int(getattr(self, name)) < 0:
                raise SegmentationError(f"{name} must be >= 0, got {getattr(self, name)}")

    def to_dict(self) -> dict[str, Any]:
        """YAML-ready dictionary."""
        return {
            "version": CALIBRATION_VERSION,
            "cable_centres_lab": [list(c) for c in self.cable_centres],
            "background_centres_lab": [list(c) for c in self.background_centres],
            "max_distance": float(self.max_distance),
            "open_kernel": int(self.open_kernel),
            "close_kernel": int(self.close_kernel),
            "min_area": int(self.min_area),
            "fit_report": _plain(self.fit_report),
        }

    def save(self, path: Path | str) -> None:
        """Write the calibration as YAML."""
        Path(path).write_text("# bt-cable cable segmentation calibration (Lab colour model)\n"
                              + yaml.safe_dump(self.to_dict(), sort_keys=False,
                                               default_flow_style=None))

    @staticmethod
    def from_dict(data: Any, source: str = "<calibration>") -> SegmentationCalibration:
        """Parse `to_dict` output.

        Raises:
            SegmentationError: Missing or ill-typed keys (named, with `source`).
        """
        if not isinstance(data, dict):
            raise SegmentationError(f"{source}: a segmentation calibration must be a mapping")
        version = data.get("version")
        if version != CALIBRATION_VERSION:
            raise SegmentationError(f"{source}: version must be {CALIBRATION_VERSION}, got "
                                    f"{version!r}")
        known = {"version", "cable_centres_lab", "background_centres_lab", "max_distance",
                 "open_kernel", "close_kernel", "min_area", "fit_report"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SegmentationError(f"{source}: unknown key(s) {', '.join(unknown)}; known: "
                                    f"{', '.join(sorted(known))}")
        try:
            return SegmentationCalibration(
                cable_centres=tuple(tuple(c) for c in data["cable_centres_lab"]),
                background_centres=tuple(tuple(c) for c in data.get("background_centres_lab")
                                         or ()),
                max_distance=float(data.get("max_distance", 25.0)),
                open_kernel=int(data.get("open_kernel", 0)),
                close_kernel=int(data.get("close_kernel", 3)),
                min_area=int(data.get("min_area", 0)),
                fit_report=dict(data.get("fit_report") or {}))
        except KeyError as exc:
            raise SegmentationError(f"{source}: missing key {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise SegmentationError(f"{source}: {exc}") from exc

    @staticmethod
    def load(path: Path | str) -> SegmentationCalibration:
        """Read a calibration written by `save`.

        Raises:
            SegmentationError: Unreadable file or bad content (naming the file).
        """
        p = Path(path)
        try:
            data = yaml.safe_load(p.read_text())
        except OSError as exc:
            raise SegmentationError(f"cannot read segmentation calibration {p}: {exc}") from exc
        except yaml.YAMLError as exc:
            raise SegmentationError(f"{p}: not valid YAML: {exc}") from exc
        return SegmentationCalibration.from_dict(data, str(p))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


class CableSegmenter:
    """Segments cables in RGB images with a `SegmentationCalibration`."""

    def __init__(self, calibration: SegmentationCalibration) -> None:
        self.calibration = calibration
        self._cable = np.asarray(calibration.cable_centres, dtype=np.float32)
        self._background = np.asarray(calibration.background_centres,
                                      dtype=np.float32).reshape(-1, 3)

    def distances(self, rgb: RgbImage) -> tuple[npt.NDArray[np.float32],
                                                npt.NDArray[np.float32]]:
        """Per pixel, the Lab distance to the nearest cable and background centre."""
        lab = _lab(rgb).reshape(-1, 3)
        d_cable = _nearest(lab, self._cable)
        d_back = _nearest(lab, self._background) if len(self._background) else \
            np.full(len(lab), np.inf, dtype=np.float32)
        shape = rgb.shape[:2]
        return d_cable.reshape(shape), d_back.reshape(shape)

    def raw_mask(self, rgb: RgbImage) -> BoolImage:
        """The colour decision alone, before morphology."""
        d_cable, d_back = self.distances(rgb)
        mask: BoolImage = (d_cable < d_back) & (d_cable <= self.calibration.max_distance)
        return mask

    def segment(self, rgb: RgbImage) -> BoolImage:
        """The cable mask (HxW bool) of an HxWx3 uint8 RGB image."""
        return postprocess(self.raw_mask(rgb), self.calibration.open_kernel,
                           self.calibration.close_kernel, self.calibration.min_area)


def _nearest(points: npt.NDArray[np.float32], centres: npt.NDArray[np.float32]
             ) -> npt.NDArray[np.float32]:
    best = np.full(len(points), np.inf, dtype=np.float32)
    for c in centres:
        d = np.sum((points - c) ** 2, axis=1)
        np.minimum(best, d, out=best)
    out: npt.NDArray[np.float32] = np.sqrt(best)
    return out


def postprocess(mask: BoolImage, open_kernel: int, close_kernel: int,
                min_area: int) -> BoolImage:
    """Opening, closing and removal of blobs smaller than `min_area` [px]."""
    m = mask.astype(np.uint8)
    if open_kernel > 1:
        m = np.asarray(cv2.morphologyEx(m, cv2.MORPH_OPEN,
                                        np.ones((open_kernel, open_kernel), np.uint8)),
                       dtype=np.uint8)
    if close_kernel > 1:
        m = np.asarray(cv2.morphologyEx(m, cv2.MORPH_CLOSE,
                                        np.ones((close_kernel, close_kernel), np.uint8)),
                       dtype=np.uint8)
    if min_area > 1:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        keep = np.zeros(n, dtype=bool)
        keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
        m = keep[labels].astype(np.uint8)
    out: BoolImage = m.astype(bool)
    return out


def mask_iou(predicted: npt.ArrayLike, truth: npt.ArrayLike) -> float:
    """Intersection over union of two boolean masks (1.0 when both are empty)."""
    a = np.asarray(predicted, dtype=bool)
    b = np.asarray(truth, dtype=bool)
    if a.shape != b.shape:
        raise SegmentationError(f"masks differ in shape: {a.shape} vs {b.shape}")
    union = int(np.count_nonzero(a | b))
    return 1.0 if union == 0 else float(np.count_nonzero(a & b)) / union


def _kmeans(samples: npt.NDArray[np.float32], k: int, seed: int) -> npt.NDArray[np.float32]:
    k = max(1, min(k, len(samples)))
    cv2.setRNGSeed(seed)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 0.1)
    _, _, centres = cv2.kmeans(samples, k, None, criteria, 3, cv2.KMEANS_PP_CENTERS)
    out: npt.NDArray[np.float32] = centres.astype(np.float32)
    return out


def fit_calibration(images: Sequence[RgbImage], masks: Sequence[npt.ArrayLike], *,
                    cable_clusters: int = 6, background_clusters: int = 10,
                    samples_per_class: int = 20000, min_area: int = 0,
                    seed: int = 0) -> SegmentationCalibration:
    """Fit the colour model to labelled images.

    Args:
        images: HxWx3 uint8 RGB images.
        masks: Their ground-truth cable masks (HxW bool).
        cable_clusters: Cable colour centres to find.
        background_clusters: Background colour centres to find.
        samples_per_class: Pixels drawn per class for k-means.
        min_area: Smallest blob kept [px].
        seed: Seed of the pixel sampling and k-means.

    Returns:
        The calibration with the best mean IoU over the grid of distances and kernels;
        its `fit_report` has that IoU per image.

    Raises:
        SegmentationError: No images, mismatched shapes, or no cable / background pixels.
    """
    if not images or len(images) != len(masks):
        raise SegmentationError(f"need as many masks as images (at least one), got "
                                f"{len(images)} images and {len(masks)} masks")
    labs, truths = [], []
    for i, (image, mask) in enumerate(zip(images, masks, strict=True)):
        lab = _lab(image)
        truth = np.asarray(mask, dtype=bool)
        if truth.shape != lab.shape[:2]:
            raise SegmentationError(f"mask {i} is {truth.shape}, image {i} is "
                                    f"{lab.shape[:2]}")
        labs.append(lab.reshape(-1, 3))
        truths.append(truth.reshape(-1))
    pixels = np.concatenate(labs)
    labels = np.concatenate(truths)
    rng = np.random.default_rng(seed)
    centres = []
    for cls, k in ((True, cable_clusters), (False, background_clusters)):
        chosen = pixels[labels == cls]
        if len(chosen) == 0:
            raise SegmentationError(f"the labelled images have no "
                                    f"{'cable' if cls else 'background'} pixels")
        if len(chosen) > samples_per_class:
            chosen = chosen[rng.choice(len(chosen), samples_per_class, replace=False)]
        centres.append(_kmeans(np.ascontiguousarray(chosen, dtype=np.float32), k, seed))
    base = SegmentationCalibration(cable_centres=tuple(map(tuple, centres[0].tolist())),
                                   background_centres=tuple(map(tuple, centres[1].tolist())),
                                   min_area=min_area)
    segmenter = CableSegmenter(base)
    shaped = [t.reshape(np.asarray(m).shape) for t, m in zip(truths, masks, strict=True)]
    dists = [segmenter.distances(img) for img in images]
    best: tuple[float, float, int, int, list[float]] | None = None
    for distance in DISTANCE_GRID:
        raws = [(dc < db) & (dc <= distance) for dc, db in dists]
        for open_k in KERNEL_GRID:
            for close_k in KERNEL_GRID:
                ious = [mask_iou(postprocess(raw, open_k, close_k, min_area), truth)
                        for raw, truth in zip(raws, shaped, strict=True)]
                score = float(np.mean(ious))
                if best is None or score > best[0] + 1e-12:
                    best = (score, distance, open_k, close_k, ious)
    if best is None:  # pragma: no cover - the grids are constants, never empty
        raise SegmentationError("no distance / kernel candidates to fit")
    score, distance, open_k, close_k, ious = best
    return SegmentationCalibration(
        cable_centres=base.cable_centres, background_centres=base.background_centres,
        max_distance=distance, open_kernel=open_k, close_kernel=close_k, min_area=min_area,
        fit_report={"images": len(images), "mean_iou": round(score, 4),
                    "iou": [round(v, 4) for v in ious], "seed": seed,
                    "cable_clusters": len(base.cable_centres),
                    "background_clusters": len(base.background_centres)})


def main(argv: Sequence[str] | None = None) -> int:
    """Fit a calibration from labelled PNG pairs: ``python -m bt_cable.perception.segmentation``.

    Each ``--pair RGB.png MASK.png`` is a colour image and its hand-labelled mask (any
    non-zero pixel is cable). Prints the fit's IoU per image; returns the exit status.
    """
    parser = argparse.ArgumentParser(
        prog="python -m bt_cable.perception.segmentation",
        description="Fit the cable segmentation's colour model to labelled images.")
    parser.add_argument("out", type=Path, help="calibration file to write (.yaml)")
    parser.add_argument("--pair", nargs=2, action="append", required=True,
                        metavar=("RGB", "MASK"), help="an image and its mask (repeatable)")
    parser.add_argument("--cable-clusters", type=int, default=6)
    parser.add_argument("--background-clusters", type=int, default=10)
    parser.add_argument("--min-area", type=int, default=0, help="smallest blob kept [px]")
    args = parser.parse_args(argv)
    images: list[RgbImage] = []
    masks: list[BoolImage] = []
    try:
        for rgb_path, mask_path in args.pair:
            bgr = cv2.imread(rgb_path, cv2.IMREAD_COLOR)
            mask = cv2.imread(mask_path, cv2.IMREAD_GRAYSCALE)
            if bgr is None or mask is None:
                raise SegmentationError(f"cannot read {rgb_path} or {mask_path} as an image")
            images.append(np.ascontiguousarray(bgr[:, :, ::-1], dtype=np.uint8))
            masks.append(np.asarray(mask > 0, dtype=bool))
        calibration = fit_calibration(images, masks, cable_clusters=args.cable_clusters,
                                      background_clusters=args.background_clusters,
                                      min_area=args.min_area)
        calibration.save(args.out)
    except SegmentationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    report = calibration.fit_report
    print(f"wrote {args.out}: mean IoU {report['mean_iou']:.3f} over {report['images']} "
          f"images (per image: {report['iou']}), max_distance {calibration.max_distance:g}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
