"""How tightly the settled cables bend, against the cable kind's minimum bend radius.

Settles each scene (the scene's own settling, as every trial starts) and computes the
discrete bend radius at every interior rod vertex. Per scene it reports the cables that
bend tighter than the minimum anywhere, and those that do so within the port zone (the
graded, finely meshed rods around the target port's axis, where the policies work).
Issue 12 asks for no settled cable tighter than the bend radius over 100 seeds of each
preset; docs/fidelity.md ("Routes and settling") says why cables of the ports next to
the bundle cannot meet it.

    MUJOCO_GL=egl python docs/results/bend/measure.py --scene small --seeds 0:100 \\
        --out docs/results/bend/small.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from bt_cable.sim.scene.cell import SceneConfig, build, cable_bends, generate_scene, settle


def measure(scene: str, seed: int) -> dict[str, object]:
    """Per-cable tightest bend of one settled scene [m], overall and in the port zone."""
    cfg = SceneConfig(preset=scene).resolved()
    assert cfg.physics is not None
    spec = generate_scene(cfg, np.random.default_rng(seed))
    model, data = build(spec)
    settle(model, data, 1.5)
    limit = cfg.physics.min_bend_radius
    bends = cable_bends(spec, model, data)
    return {"seed": seed, "limit": limit, "cables": len(bends),
            "tight": [(b.cable.port, round(b.tightest * 100, 2))
                      for b in bends if b.tightest < limit],
            "tight_near_port": [(b.cable.port, round(b.tightest_near_port * 100, 2))
                                for b in bends if b.tightest_near_port is not None
                                and b.tightest_near_port < limit]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="small")
    parser.add_argument("--seeds", default="0:100", help="first:last (exclusive)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    lo, hi = (int(v) for v in args.seeds.split(":"))
    rows = []
    for seed in range(lo, hi):
        row = measure(args.scene, seed)
        rows.append(row)
        print(f"seed {seed}: {len(row['tight'])} of {row['cables']} cables tighter than "
              f"{row['limit'] * 100:.1f} cm (ports, cm: {row['tight']}); in the port zone: "
              f"{row['tight_near_port']}", flush=True)
        args.out.write_text(json.dumps({"scene": args.scene, "rows": rows}, indent=1) + "\n")
    scenes = sum(bool(r["tight"]) for r in rows)
    near = sum(bool(r["tight_near_port"]) for r in rows)
    total = sum(len(r["tight"]) for r in rows if isinstance(r["tight"], list))
    print(f"{args.scene}: {scenes} of {len(rows)} scenes have a cable tighter than the bend "
          f"radius ({total} cables in all); {near} scenes have one in the port zone")
    return 0


if __name__ == "__main__":
    sys.exit(main())
