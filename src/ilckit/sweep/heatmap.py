"""The heat map of a sweep over its first two axes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from ilckit.sweep.grid import PARAMETERS, Axis

#: Columns a heat map can show (lower is better for each), with their labels.
METRICS = {
    "iterations_to_success": "first successful iteration",
    "final_error_mm": "RMS position error, last iteration [mm]",
    "final_error_mrad": "RMS joint error, last iteration [mrad]",
    "mean_delta_force_N": "mean ||Delta F|| [N]",
    "peak_force_N": "peak contact force [N]",
}


def heatmap_table(
    rows: Sequence[dict[str, object]], axes: Sequence[Axis], metric: str, reduce: str = "best"
) -> tuple[list[list[float]], list[list[str]]]:
    """Cell values and texts over the first two axes (one row for one axis), rows[y][x].

    Each cell reduces the rows of its settings (over the other axes) to the lowest value
    (``best``) or the mean (``mean``) of those with a value; iterations to success counts
    only the settings that succeeded. A cell's text adds ``(ok/n)`` when some have no value
    and the number that diverged.
    """
    x_axis, y_axis = axes[0], axes[1] if len(axes) > 1 else None
    cells: dict[tuple[int, int], list[dict[str, object]]] = {}
    for row in rows:
        ix = x_axis.values.index(row[x_axis.name])  # type: ignore[arg-type]
        iy = 0 if y_axis is None else y_axis.values.index(row[y_axis.name])  # type: ignore[arg-type]
        cells.setdefault((ix, iy), []).append(row)
    ny = 1 if y_axis is None else len(y_axis.values)
    values = [[math.nan] * len(x_axis.values) for _ in range(ny)]
    texts = [["not run"] * len(x_axis.values) for _ in range(ny)]
    for (ix, iy), cell in cells.items():
        found = [float(r[metric]) for r in cell if r.get(metric) is not None and math.isfinite(float(r[metric]))]  # type: ignore[arg-type]
        n, diverged = len(cell), sum(bool(r["diverged"]) for r in cell)
        if found:
            value = min(found) if reduce == "best" else sum(found) / len(found)
            values[iy][ix] = value
            integral = metric == "iterations_to_success" and value == int(value)
            text = f"{int(value)}" if integral else f"{value:.3g}"
        else:
            text = "none" if metric == "iterations_to_success" else "n/a"
        if n > 1 and 0 < len(found) < n:
            text += f" ({len(found)}/{n})"
        if diverged:
            text += "\ndiverged" if n == 1 else f"\n{diverged}/{n} diverged"
        texts[iy][ix] = text
    return values, texts


def plot_heatmap(
    rows: Sequence[dict[str, object]], axes: Sequence[Axis], path: Path, *, scenario: str, metric: str,
    reduce: str = "best", iterations: int | None = None, units: Mapping[str, str] | None = None,
) -> Path:  # fmt: skip
    """Save the heat map of ``metric`` over the first two axes, each cell annotated (see :func:`heatmap_table`).

    ``iterations`` (per setting) only goes into the title; ``units``: each axis's (default: the scenario's table).
    """
    units = units if units is not None else {name: p.unit for name, p in PARAMETERS[scenario].items()}
    import numpy as np
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    values, texts = heatmap_table(rows, axes, metric, reduce)
    grid = np.ma.masked_invalid(np.array(values, dtype=float))
    nx, ny = len(values[0]), len(values)
    fig = Figure(figsize=(max(5.0, 0.95 * nx + 2.8), max(3.2, 0.7 * ny + 2.2)))
    ax = fig.subplots()
    cmap = colormaps["viridis_r"].with_extremes(bad="0.85")
    finite = grid.compressed()
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    norm = Normalize(low, high if high > low else low + 1.0)
    image = ax.imshow(grid, cmap=cmap, norm=norm, origin="lower", aspect="auto")
    fig.colorbar(image, ax=ax, label=METRICS.get(metric, metric))
    for iy in range(ny):
        for ix in range(nx):
            value = values[iy][ix]
            r, g, b, _ = cmap(norm(value)) if math.isfinite(value) else (0.85, 0.85, 0.85, 1)
            color = "k" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "w"
            ax.text(ix, iy, texts[iy][ix], ha="center", va="center", fontsize=8, color=color)
    x_axis = axes[0]
    ax.set_xticks(range(nx), [f"{v:.3g}" for v in x_axis.values])
    ax.set_xlabel(_axis_label(x_axis, units))
    if len(axes) > 1:
        ax.set_yticks(range(ny), [f"{v:.3g}" for v in axes[1].values])
        ax.set_ylabel(_axis_label(axes[1], units))
    else:
        ax.set_yticks([])
    others = [a.name for a in axes[2:]]
    how = "lowest" if reduce == "best" else "mean"
    detail = f"{how} over {', '.join(others)}; " if others else ""
    within = f" in {iterations} iterations" if iterations else ""
    empty = f"grey: no success{within}" if metric == "iterations_to_success" else "grey: no value"
    ax.set_title(f"{scenario}: {METRICS.get(metric, metric)}\n{detail}{empty}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def import_plotting() -> None:
    """Import matplotlib's Agg backend (a thread does it while the workers start)."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


def _axis_label(axis: Axis, units: Mapping[str, str]) -> str:
    unit = units.get(axis.name, "")
    return f"{axis.name} [{unit}]" if unit else axis.name
