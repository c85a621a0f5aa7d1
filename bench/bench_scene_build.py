"""Cost of putting a scene together: assembly (MjSpec) and compile, per preset.

Usage (from the repository root):

    .venv/bin/python bench/bench_scene_build.py [--seed 0] [--repeats 5]
        [--mjcf DIR]

For each preset the seed's scene is generated once; then, `--repeats` times, it is
assembled (`assemble`) and compiled (`MjSpec.compile`), and built as the backend builds it
(`build`: compile, straight rest shapes, park pose). With `--mjcf DIR`, the files
`DIR/<preset>_<seed>.xml` (a scene's MJCF text, e.g. as the former text template wrote
it: `generate_scene(...).xml` at commit 567ae53) are also compiled with
`MjModel.from_xml_string`, alternating with the assembly in this process, and the
models compared (`bit-equal` when every model array is the same). Prints the median
wall time of each step [ms].
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from datetime import UTC, datetime
from pathlib import Path

import mujoco
import numpy as np
from machine import cpu_model

from bt_cable.backends import BackendOptions
from bt_cable.sim.backend import scene_config
from bt_cable.sim.scene import assemble, build, generate_scene


def _equal(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    for name in dir(a):
        if name.startswith("_"):
            continue
        value = getattr(a, name)
        if isinstance(value, np.ndarray) and not np.array_equal(value, getattr(b, name)):
            return False
    return bytes(a.names) == bytes(b.names)


def _ms(samples: list[float]) -> str:
    return f"{1e3 * statistics.median(samples):.1f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--mjcf", type=Path, default=None)
    args = parser.parse_args()
    print(f"# scene build, {datetime.now(UTC):%Y-%m-%d}, {cpu_model()}, "
          f"python {platform.python_version()}, mujoco {mujoco.__version__}, "
          f"seed {args.seed}, {args.repeats} repeats (medians, ms)")
    print("| preset | assemble | compile | assemble + compile | build | "
          "from_xml_string (text) | text model equal |")
    print("|---|---|---|---|---|---|---|")
    for preset in ("small", "default"):
        options = BackendOptions(seed=args.seed, scene=preset)
        rng, _ = np.random.default_rng(args.seed).spawn(2)  # as the backend draws it
        spec = generate_scene(scene_config(options), rng)
        text = None
        if args.mjcf is not None and (args.mjcf / f"{preset}_{args.seed}.xml").exists():
            text = (args.mjcf / f"{preset}_{args.seed}.xml").read_text()
        t_asm, t_cmp, t_build, t_text = [], [], [], []
        model = text_model = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            mjspec = assemble(spec)
            t1 = time.perf_counter()
            model = mjspec.compile()
            t2 = time.perf_counter()
            t_asm.append(t1 - t0)
            t_cmp.append(t2 - t1)
            t0 = time.perf_counter()
            build(spec)
            t_build.append(time.perf_counter() - t0)
            if text is not None:
                t0 = time.perf_counter()
                text_model = mujoco.MjModel.from_xml_string(text)
                t_text.append(time.perf_counter() - t0)
        total = [a + c for a, c in zip(t_asm, t_cmp, strict=True)]
        equal = "-"
        if text_model is not None and model is not None:
            equal = "bit-equal" if _equal(model, text_model) else "differs"
        print(f"| {preset} | {_ms(t_asm)} | {_ms(t_cmp)} | {_ms(total)} | {_ms(t_build)} | "
              f"{_ms(t_text) if t_text else '-'} | {equal} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
