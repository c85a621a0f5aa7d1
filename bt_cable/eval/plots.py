"""Figures of a report as PNG (matplotlib, Agg): rates, threshold sensitivity, heatmaps."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bt_cable.eval.summary import Summary, curve_key, heatmap_key


def _pyplot() -> Any:
    # here: matplotlib is heavy: loaded only when a report draws its figures
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # here: after choosing the Agg backend

    return plt


def conditions(summary: Summary) -> list[tuple[str, str]]:
    """(preset, env_class) pairs of the summary, sorted."""
    return sorted({(r.preset, r.env_class) for r in summary.rates})


def _slug(*parts: str) -> str:
    return "_".join(p.replace("-", "") for p in parts)


def plot_rates(summary: Summary, folder: Path) -> list[Path]:
    """Fig. 10a: clearance rate per policy (bars per port state, 95% Wilson intervals),
    and mean occlusion before/after per policy; one PNG per condition."""
    plt = _pyplot()
    paths = []
    for preset, env in conditions(summary):
        rows = [r for r in summary.rates if r.preset == preset and r.env_class == env]
        policies = sorted({r.policy for r in rows})
        ports = sorted({r.port_state for r in rows})
        fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
        width = 0.8 / max(1, len(ports))
        for i, port in enumerate(ports):
            xs: list[float] = []
            ys: list[float] = []
            errs: list[list[float]] = [[], []]
            for j, policy in enumerate(policies):
                row = next((r for r in rows if r.policy == policy and r.port_state == port), None)
                if row is None or not row.measured:
                    continue
                xs.append(j + (i - (len(ports) - 1) / 2) * width)
                ys.append(100 * row.rate)
                errs[0].append(100 * max(0.0, row.rate - row.low))
                errs[1].append(100 * max(0.0, row.high - row.rate))
            left.bar(xs, ys, width, yerr=errs, capsize=3, label=port)
        left.set_xticks(range(len(policies)), policies)
        left.set_ylim(0, 105)
        left.set_ylabel("clearance rate [%]")
        left.set_title(f"clearance rate ({preset}, {env})")
        left.legend(title="port")
        for i, port in enumerate(ports):
            xs, before, after = [], [], []
            for j, policy in enumerate(policies):
                row = next((r for r in rows if r.policy == policy and r.port_state == port), None)
                if row is None or row.mean_before is None or row.mean_after is None:
                    continue
                xs.append(j + (i - (len(ports) - 1) / 2) * width)
                before.append(100 * row.mean_before)
                after.append(100 * row.mean_after)
            right.bar(xs, before, width, color="lightgray", edgecolor="gray",
                      label="before" if i == 0 else None)
            right.bar(xs, after, width * 0.6, label=f"after ({port})")
        right.set_xticks(range(len(policies)), policies)
        right.set_ylabel("mean occlusion of the region [%]")
        right.set_title("occlusion before / after")
        right.legend()
        fig.tight_layout()
        path = folder / f"rates_{_slug(preset, env)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_thresholds(summary: Summary, folder: Path) -> list[Path]:
    """Fig. 7: clearance rate vs occlusion threshold per policy; one PNG per condition."""
    plt = _pyplot()
    paths = []
    xs = [100 * t for t in summary.thresholds]
    for preset, env in conditions(summary):
        rows = [r for r in summary.rates if r.preset == preset and r.env_class == env]
        ports = sorted({r.port_state for r in rows})
        fig, axes = plt.subplots(1, len(ports), figsize=(5 * len(ports), 4), squeeze=False)
        for ax, port in zip(axes[0], ports, strict=True):
            for policy in sorted({r.policy for r in rows if r.port_state == port}):
                curve = summary.curves.get(curve_key(preset, env, port, policy))
                if curve is not None:
                    ax.plot(xs, [100 * c for c in curve], label=policy)
            if summary.threshold is not None:
                ax.axvline(100 * summary.threshold, color="gray", linestyle=":",
                           label=f"o_th = {100 * summary.threshold:g}%")
            ax.set_xlabel("occlusion threshold o_th [%]")
            ax.set_ylabel("clearance rate [%]")
            ax.set_ylim(0, 105)
            ax.set_title(f"{port} port ({preset}, {env})")
            ax.legend()
        fig.tight_layout()
        path = folder / f"threshold_{_slug(preset, env)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_heatmaps(summary: Summary, folder: Path) -> list[Path]:
    """Fig. 10b: mean cable pixel density in the clearance region, before (all scenes) and
    after each policy; rows are port states; one PNG per condition."""
    plt = _pyplot()
    paths = []
    for preset, env in conditions(summary):
        rows = [r for r in summary.rates if r.preset == preset and r.env_class == env]
        ports = sorted({r.port_state for r in rows})
        policies = sorted({r.policy for r in rows})
        columns = ["before", *policies]
        grids = {(p, c): summary.heatmaps.get(heatmap_key(preset, env, p, c))
                 for p in ports for c in columns}
        if not any(g is not None for g in grids.values()):
            continue
        fig, axes = plt.subplots(len(ports), len(columns),
                                 figsize=(2.6 * len(columns), 1.7 * len(ports) + 0.6),
                                 squeeze=False)
        image = None
        for i, port in enumerate(ports):
            for j, column in enumerate(columns):
                ax = axes[i][j]
                ax.set_xticks([])
                ax.set_yticks([])
                grid = grids[(port, column)]
                if grid is None:
                    ax.axis("off")
                else:
                    image = ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="magma",
                                      interpolation="nearest")
                ax.set_title(column if i == 0 else "", fontsize=9)
                if j == 0:
                    ax.set_ylabel(port, fontsize=9)
        if image is not None:
            fig.colorbar(image, ax=axes, shrink=0.8, label="cable pixel density")
        fig.suptitle(f"cable density in the clearance region ({preset}, {env})", fontsize=10)
        path = folder / f"heatmaps_{_slug(preset, env)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
