"""The seeds of one reproduction summarised: first success per seed, its median and range, what was kept."""

from __future__ import annotations

import numpy as np

LAWS = ("paper_law", "recommended", "irlc", "ilc")


def kept_fraction(success: list[bool]) -> float | None:
    """Share of the iterations after the first success that succeed too (None without a success or after it)."""
    first = next((i for i, ok in enumerate(success) if ok), None)
    later = success[first + 1 :] if first is not None else []
    return None if not later else float(np.mean(later))


def aggregate(summaries: list[dict[str, object]]) -> dict[str, object]:
    """Per law: first success per seed, its median and range, the kept fraction, the stop reasons."""
    out: dict[str, object] = {"seeds": list(range(len(summaries)))}
    learned = [k for k, v in summaries[0].items() if isinstance(v, dict) and "success" in v and k not in LAWS]
    for law in [*LAWS, *learned]:  # the laws of a reproduction, then any other learning run (isolation variants)
        if law not in summaries[0]:
            continue
        per_seed = [s[law] for s in summaries]  # type: ignore[index]
        firsts = [p["iterations_to_success"] for p in per_seed]
        found = [f for f in firsts if f is not None]
        kept = [kept_fraction(p["success"]) for p in per_seed]
        out[law] = {
            "iterations_to_success": firsts,
            "median": float(np.median(found)) if found else None,
            "range": [min(found), max(found)] if found else None,
            "succeeded": len(found),
            "kept_fraction": kept,
            "stop_reason": [p.get("stop_reason", "") for p in per_seed],
        }
    if "rows" in summaries[0]:  # the RA605 table: the median of each number over the seeds
        out["rows_median"] = _rows_median([s["rows"] for s in summaries])
    for key, value in summaries[0].items():  # a table inside an isolation variant
        if isinstance(value, dict) and "rows" in value:
            out[key] = {"rows_median": _rows_median([s[key]["rows"] for s in summaries])}  # type: ignore[index]
    return out


def _rows_median(rows: list[object]) -> dict[str, dict[str, list[float]]]:
    """The median over the seeds of each number of a Table 1 (``{row: {rms_deg, max_deg}}`` per seed)."""
    return {
        row: {m: np.median([r[row][m] for r in rows], axis=0).tolist() for m in ("rms_deg", "max_deg")}  # type: ignore[index]
        for row in rows[0]  # type: ignore[attr-defined]
    }
