"""Array kernels of the learning laws: compiled in ``ilckit._kernels``, with numpy and scipy as the reference.

A learning update is a few dozen passes over a trial's samples: pose errors
(quaternion logarithms), poses moved by offsets (rotation exponentials), rotation
matrices, IIR filters and finiteness checks. On a 10 s, 1 kHz trial numpy spends
more time dispatching those passes on (N, 3) and (N, 4) arrays than computing
them, and :func:`scipy.signal.lfilter` takes about 8 ns per sample; the compiled
kernels (``src/ilckit/_native/kernels.cpp``) do each in one loop over the samples. Their
extension is standard C++ alone: importing it loads neither MuJoCo nor Pinocchio.

The numpy code in :mod:`ilckit.geometry` and :mod:`ilckit.analysis.irlc`, and scipy's
filters, stay the reference: they run when the extension is missing and inside
:func:`reference`, and ``tests/test_kernels.py`` checks both paths agree (every
kernel to 1e-12, every law's update to 1e-9).

The module is longer than ilckit's usual 400 lines for a reason: it is one short wrapper per
compiled kernel (argument checks, the call, None when the extension is missing or
:func:`reference` is active), all alike and read together; split, each piece would repeat
the same import and fallback glue.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np

from ilckit.trial import CMD_POSE, POSE, REF_POSE, TWIST, T

_state: dict[str, object] = {"enabled": True, "module": None, "loaded": False, "error": ""}


def _module() -> object | None:
    """The compiled extension, or None (missing, or switched off by :func:`reference`)."""
    if not _state["enabled"]:
        return None
    if not _state["loaded"]:
        try:
            from ilckit import _kernels  # type: ignore[attr-defined]  # standard C++ only
        except ImportError as exc:  # a source tree without the build: the numpy reference runs
            _kernels, _state["error"] = None, str(exc)
        _state["module"], _state["loaded"] = _kernels, True
    return _state["module"]


def compiled() -> bool:
    """True if the kernels run compiled (the extension is importable and :func:`reference` is not active)."""
    return _module() is not None


def why_not() -> str:
    """Why the kernels run the numpy reference ('' if they run compiled).

    A build without ``ilckit._kernels`` (reinstall: ``pip install -e .``) makes every update 3-19
    times slower, with the same results.
    """
    if not _state["enabled"]:
        return "inside kernels.reference(): the numpy and scipy reference code runs"
    if _module() is not None:
        return ""
    return f"the compiled kernels ilckit._kernels are not available ({_state['error']})"


@contextlib.contextmanager
def reference() -> Iterator[None]:
    """Run the numpy and scipy reference code instead of the compiled kernels inside the block."""
    before = _state["enabled"]
    _state["enabled"] = False
    try:
        yield
    finally:
        _state["enabled"] = before


def _float_rows(array: np.ndarray, cols: int) -> np.ndarray | None:
    """``array`` as a 2-D float64 view with ``cols`` columns, or None if it is not one."""
    if array.dtype != np.float64 or array.ndim != 2 or array.shape[1] != cols or array.shape[0] == 0:
        return None
    return array


def _per_sample(
    kernel: str, first: np.ndarray, second: np.ndarray, cols: tuple[int, int], out_cols: int
) -> np.ndarray | None:
    """``kernel(first, second, out)`` on two (N, cols) arrays into a new (N, out_cols); None if not applicable."""
    module = _module()
    if module is None:
        return None
    a, b = _float_rows(np.asarray(first), cols[0]), _float_rows(np.asarray(second), cols[1])
    if a is None or b is None or len(a) != len(b):
        return None
    out = np.empty((len(a), out_cols))
    getattr(module, kernel)(a, b, out)
    return out


def pose_error(target: np.ndarray, actual: np.ndarray) -> np.ndarray | None:
    """Compiled :func:`ilckit.geometry.pose_error_series` of two (N, 7) arrays; None if not applicable."""
    return _per_sample("pose_error", target, actual, (7, 7), 6)


def pose_errors(ref: np.ndarray, pose: np.ndarray, cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``pose_error_series(ref, pose)`` and ``pose_error_series(cmd, ref)`` as rows per DOF, (6, N) each.

    One compiled pass over the three (N, 7) arrays, which also checks that their every value is
    finite: None without the kernels or if one is not (the caller's own check then names it).
    """
    module = _module()
    if module is None:
        return None
    arrays = [_float_rows(np.asarray(x), 7) for x in (ref, pose, cmd)]
    if any(x is None or len(x) != len(ref) for x in arrays):
        return None
    error, offset = np.empty((6, len(ref))), np.empty((6, len(ref)))
    if not module.pose_errors(*arrays, error.T, offset.T):  # type: ignore[attr-defined]
        return None
    return error, offset


#: Samples per tile of the compiled Q/L correction; its odd padding must lie within the first tile.
QL_TILE = 512


def ql_correction(
    ref: np.ndarray,
    pose: np.ndarray,
    cmd: np.ndarray,
    complement: tuple[np.ndarray, np.ndarray, np.ndarray],
    inverse: tuple[np.ndarray, np.ndarray, np.ndarray],
    leads: list[int],
    low_pass: tuple[np.ndarray, np.ndarray, np.ndarray],
    padlen: int,
) -> np.ndarray | None:
    """The Q/L law's new offsets (N, 6) from a trial's (N, 7) poses, in one compiled call.

    What :meth:`ilckit.learning.ql_ilc.QLILC.update` computes (see there): the error
    ``pose_error_series(ref, pose)`` and the offset ``pose_error_series(cmd, ref)`` per DOF, (1 - H) e,
    each DOF's G~^-1 on it advanced by its lead (the last ``lead`` samples held), plus the offset,
    then Q forwards and backwards with ``padlen`` samples of odd padding. ``complement`` and
    ``low_pass`` are first-order (b, a, zi); ``inverse`` has one row per DOF. None without the
    kernels, for filters above 17 taps or ``padlen`` >= :data:`QL_TILE`, or if a pose value is not
    finite (the caller's own check then names the array).
    """
    module = _module()
    if module is None or inverse[0].shape[1] > 17 or padlen >= QL_TILE:
        return None
    arrays = [_float_rows(np.asarray(x), 7) for x in (ref, pose, cmd)]
    if any(x is None or len(x) != len(ref) for x in arrays):
        return None

    def first_order(filt: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:  # b0 b1 a0 a1 zi
        b, a, zi = (np.ravel(part) for part in filt)
        return np.concatenate([b, np.zeros(2 - len(b)), a, np.zeros(2 - len(a)), zi])

    out = np.empty((len(ref), 6))
    finite = module.ql_correction(  # type: ignore[attr-defined]
        *arrays,
        first_order(complement),
        *inverse,
        np.asarray(leads, dtype=np.int64),
        first_order(low_pass),
        padlen,
        out.T,
    )
    return out if finite else None


def offset_poses(poses: np.ndarray, offset: np.ndarray) -> np.ndarray | None:
    """Compiled :func:`ilckit.geometry.offset_poses` of (N, 7) poses and (N, 6) offsets; None if not applicable."""
    return _per_sample("offset_poses", poses, offset, (7, 6), 7)


def quat_to_matrix(quat: np.ndarray) -> np.ndarray | None:
    """Compiled :func:`ilckit.geometry.quat_to_matrix` of (N, 4) quaternions, (N, 3, 3); None if not applicable."""
    module = _module()
    if module is None:
        return None
    q = _float_rows(np.asarray(quat), 4)
    if q is None:
        return None
    out = np.empty((len(q), 3, 3))
    module.quat_to_matrix(q, out.reshape(len(q), 9))  # type: ignore[attr-defined]
    return out


def offset_reference(
    base: np.ndarray, offset: np.ndarray, *, against: np.ndarray | None = None, poses: bool = False
) -> dict[str, np.ndarray] | None:
    """Positions, rotation matrices (and poses, and the step against ``against``) of ``offset_poses(base, offset)``.

    Returns:
        ``{"position": (N, 3), "rotation": (N, 3, 3)}``, plus ``"poses"`` (N, 7) if asked and
        ``"step"`` = ``pose_error_series(moved, against)`` (N, 6) if ``against`` is given;
        None without the compiled kernels. Every array is new.
    """
    module = _module()
    if module is None:
        return None
    n = len(base)
    out = {"position": np.empty((n, 3)), "rotation": np.empty((n, 3, 3))}
    if poses:
        out["poses"] = np.empty((n, 7))
    if against is not None:
        out["step"] = np.empty((n, 6))
    module.offset_reference(  # type: ignore[attr-defined]
        base, offset, out["position"], out["rotation"].reshape(n, 9), out.get("poses"), against, out.get("step")
    )
    return out


def irlc_step(
    trial: object, r_gain: np.ndarray, gain: np.ndarray, damping: np.ndarray, ref_rate: np.ndarray | None
) -> tuple[np.ndarray, float] | None:
    """IRLC's step gain * zeta (N, 6) and the integral of zeta^T D zeta (V / beta).

    zeta = R e - xi_dot (+ ``ref_rate``: xi_dot_R for the full error rate), as
    :func:`ilckit.analysis.irlc.zeta` and :func:`~ilckit.analysis.irlc.index_of_zeta`. The pass
    also checks that every value of ref_pose, pose and twist is finite: None without the kernels
    or if one is not (the caller's own check then names it).
    """
    module = _module()
    if module is None:
        return None
    t = trial[T]  # type: ignore[index]
    step = np.empty((len(t), 6))
    signals = [trial[name] for name in (REF_POSE, POSE, TWIST)]  # type: ignore[index]
    integral, finite = module.irlc_step(*signals, ref_rate, r_gain, gain, damping, t, step)  # type: ignore[attr-defined]
    return (step, float(integral)) if finite else None


def pd_update(
    u: np.ndarray, e: np.ndarray, sign: float, gp: np.ndarray, gd: np.ndarray, dt: float, lead: int
) -> np.ndarray | None:
    """P/PD-type ILC's new input u + sign (gp e + gd e_dot)(k + lead), (N, dof), from (N, dof) u and e (any strides).

    e_dot is ``np.gradient(e, dt, axis=0)``; the last ``lead`` samples hold. None without the kernels.
    """
    module = _module()
    if module is None:
        return None
    out = np.empty(u.shape)
    module.pd_update(u.T, e.T, sign, gp, gd, dt, lead, out.T)  # type: ignore[attr-defined]
    return out


StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, float]


def riccati_bank(models: list[StateSpace], we: float, wr: float, samples: int) -> dict[str, np.ndarray] | None:
    """Norm-optimal ILC's Riccati feedback for models (A, B, C, D) of one order, stacked for :func:`riccati_solve`.

    ``wr`` = wu + wd. The feedback K_k and 1 / H_k depend on the models, the weights and the
    trial length only. None without the kernels or for models of different orders (or above 8).
    See ``riccati_gains`` in ``src/ilckit/_native/kernels.hpp``.
    """
    module = _module()
    orders = {len(b) for _, b, _, _ in models}
    if module is None or len(orders) != 1 or not 1 <= orders.pop() <= 8:
        return None
    n = len(models[0][1])
    bank = {
        "A": np.ascontiguousarray([a for a, _, _, _ in models], dtype=float),
        "B": np.ascontiguousarray([b for _, b, _, _ in models], dtype=float),
        "C": np.ascontiguousarray([c for _, _, c, _ in models], dtype=float),
        "D": np.array([d for _, _, _, d in models], dtype=float),
        "K": np.empty((len(models), samples, n)),
        "hinv": np.empty((len(models), samples)),
    }
    for i in range(len(models)):
        args = (bank["A"][i], bank["B"][i], bank["C"][i], float(bank["D"][i]), we, wr)
        module.riccati_gains(*args, bank["K"][i], bank["hinv"][i])  # type: ignore[attr-defined]
    return bank


def riccati_solve(
    bank: dict[str, np.ndarray],
    we: float,
    wu: float,
    r: np.ndarray,
    u: np.ndarray,
    *,
    sign: float = 1.0,
    total: bool = False,
) -> np.ndarray:
    """The changes du (N, m) minimizing we ||sign r - G du||^2 + wu ||u + du||^2 + wd ||du||^2 per column.

    ``bank`` from :func:`riccati_bank` (with the same weights); ``r`` and ``u`` (N, m), any strides.
    ``total``: return u + du instead.
    """
    out = np.empty(r.shape)
    b = bank
    _module().riccati_solve(  # type: ignore[union-attr]
        b["A"], b["B"], b["C"], b["D"], b["K"], b["hinv"], we, wu, sign, total, r, u, out
    )
    return out


def norm_optimal_reference(trial: object, bank: dict[str, np.ndarray], we: float, wu: float) -> np.ndarray | None:
    """Norm-optimal ILC's new Cartesian reference offsets u + du (N, 6) from a trial's poses, compiled.

    r = ``pose_error_series(ref_pose, pose)``, u = ``pose_error_series(cmd_pose, ref_pose)``, and du
    as :func:`riccati_solve` (``bank`` from :func:`riccati_bank` for the six DOFs), in one pass each
    way over the poses. None without the kernels, or if a pose value is not finite (the caller's
    own check then names the array).
    """
    module = _module()
    if module is None:
        return None
    arrays = [_float_rows(np.asarray(trial[name]), 7) for name in (REF_POSE, POSE, CMD_POSE)]  # type: ignore[index]
    if any(x is None or len(x) != len(arrays[0]) for x in arrays):
        return None
    out = np.empty((len(arrays[0]), 6))
    b = bank
    args = (b["A"], b["B"], b["C"], b["D"], b["K"], b["hinv"], we, wu, out)
    return out if module.norm_optimal_reference(*arrays, *args) else None  # type: ignore[attr-defined]


def abs_max_columns(values: np.ndarray) -> np.ndarray:
    """The largest |x| in every column of a 2-D array, (m,)."""
    module = _module()
    if module is None or values.dtype != np.float64 or values.ndim != 2 or len(values) == 0:
        # per column on contiguous rows: numpy reduces a long (N, m) array along axis 0 many times slower
        return np.abs(np.ascontiguousarray(values.T)).max(axis=1)
    out = np.empty(values.shape[1])
    module.abs_max_columns(values, out)  # type: ignore[attr-defined]
    return out


def rms_columns(values: np.ndarray) -> np.ndarray:
    """sqrt(mean(x^2)) of every column of a 2-D array with rows, (m,)."""
    module = _module()
    if module is None or values.dtype != np.float64 or values.ndim != 2 or len(values) == 0:
        return np.sqrt(np.mean(values**2, axis=0))
    out = np.empty(values.shape[1])
    module.rms_columns(values, out)  # type: ignore[attr-defined]
    return out


def all_finite(array: np.ndarray) -> bool:
    """True if every value of ``array`` is finite (one compiled pass over a C-contiguous float64 array)."""
    module = _module()
    if module is not None and array.dtype == np.float64 and array.flags.c_contiguous:
        return bool(module.all_finite(array))  # type: ignore[attr-defined]
    return bool(np.isfinite(array).all())


def time_steps(t: np.ndarray) -> tuple[int, int, float, float, float] | None:
    """(first non-finite sample, first step <= 0, mean, min and max step) of a 1-D time column; -1: none.

    The mean is ``np.mean(np.diff(t))`` to the bit (numpy's pairwise summation).

    None without the compiled kernels or for other than a contiguous float64 column.
    """
    module = _module()
    if module is None or t.dtype != np.float64 or t.ndim != 1 or not t.flags.c_contiguous:
        return None
    return module.time_steps(t)  # type: ignore[attr-defined]


def lfilter(
    b: np.ndarray,
    a: np.ndarray,
    rows: np.ndarray,
    zi: np.ndarray,
    *,
    reverse: bool = False,
    trim: int = 0,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """``scipy.signal.lfilter(b[r], a[r], rows[r], zi=zi[r])`` of every row r of ``rows`` (m, N), as (m, N).

    Args:
        b: Numerator in powers of z^-1: one (taps,) for every row, or one per row (m, taps).
        a: Denominator, the same shape as ``b`` (pad the shorter of the two with zeros), a[0] != 0.
        rows: Signals along the last axis, (m, N).
        zi: Initial states, (m, taps - 1) (e.g. ``lfilter_zi(b, a) * x[0]``).
        reverse: Filter each row from its last sample to its first: ``lfilter(b, a, row[::-1])[::-1]``.
        trim: Return samples ``trim`` to ``N - trim - 1`` only, (m, N - 2 trim).
        out: Where to write the result ((m, N - 2 trim), any strides), instead of a new array.
    """
    b = b if b.ndim == 2 and b.dtype == np.float64 else np.atleast_2d(np.asarray(b, dtype=float))
    a = a if a.ndim == 2 and a.dtype == np.float64 else np.atleast_2d(np.asarray(a, dtype=float))
    taps = max(a.shape[1], b.shape[1])
    b, a = _padded(b, taps), _padded(a, taps)
    module = _module()
    n = rows.shape[1]
    if module is None or taps > 17:
        from scipy import signal  # the reference path only: importing scipy costs 0.5 s or more

        x = rows[:, ::-1] if reverse else rows
        if len(b) == 1:
            y, _ = signal.lfilter(b[0], a[0], x, axis=-1, zi=zi)
        else:
            y = np.stack([signal.lfilter(b[r], a[r], x[r], zi=zi[r])[0] for r in range(len(x))])
        y = (y[:, ::-1] if reverse else y)[:, trim : n - trim]
        if out is None:
            return y
        out[...] = y
        return out
    if out is None:
        out = np.empty((len(rows), n - 2 * trim))
    elif np.shares_memory(out, rows) and not (trim == 0 and out.strides == rows.strides and _same_start(out, rows)):
        # in place is safe sample for sample (each is read before it is written), any other overlap is not
        out[...] = lfilter(b, a, rows, zi, reverse=reverse, trim=trim)
        return out
    module.lfilter(b, a, rows, zi, out, reverse, trim)  # type: ignore[attr-defined]
    return out


def _same_start(a: np.ndarray, b: np.ndarray) -> bool:
    return a.__array_interface__["data"][0] == b.__array_interface__["data"][0]


def _padded(coefficients: np.ndarray, taps: int) -> np.ndarray:
    """(k, n) ``coefficients`` with trailing zeros up to ``taps`` columns (``np.pad``'s result, faster)."""
    if coefficients.shape[1] == taps:
        return coefficients
    return np.hstack([coefficients, np.zeros((len(coefficients), taps - coefficients.shape[1]))])


Cascade = tuple[np.ndarray, np.ndarray, np.ndarray]


def cascade(sections: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Cascade:
    """Filter sections [(b, a, zi)] stacked for :func:`zero_phase`: b, a (S, k, taps), zi (S, k, taps - 1).

    Args:
        sections: (b, a, zi) per section, zi its steady state for a unit input (``lfilter_zi(b, a)``,
            or a row of ``sosfilt_zi(sos)``); each of b, a and zi is one row for every signal or
            one row per signal (k of them).
    """
    rows = max(np.atleast_2d(part).shape[0] for section in sections for part in section)
    taps = max(np.atleast_2d(part).shape[1] for b, a, _ in sections for part in (b, a))
    out = np.zeros((3, len(sections), rows, taps))
    for s, section in enumerate(sections):
        for i, part in enumerate(section):
            part = np.atleast_2d(np.asarray(part, dtype=float))
            out[i, s, :, : part.shape[1]] = part  # broadcasts one row to every signal
    return out[0], out[1], np.ascontiguousarray(out[2, :, :, : taps - 1])


def zero_phase(filters: Cascade, rows: np.ndarray, padlen: int, *, out: np.ndarray | None = None) -> np.ndarray:
    """A cascade of filters run forwards and backwards over every row of ``rows`` (m, N): no phase lag.

    :func:`scipy.signal.filtfilt`'s arithmetic for one section, :func:`scipy.signal.sosfiltfilt`'s
    for second-order sections (the same operations, section after section; tested against both),
    with the initial conditions designed once (:func:`cascade`).

    Args:
        filters: The sections, from :func:`cascade`.
        rows: Signals along the last axis, (m, N).
        padlen: Samples of odd extension at both ends (removed again), < N.
        out: Where to write the (m, N) result (any strides, e.g. the transpose of an (N, m) array).
    """
    b, a, zi = filters
    module = _module()
    if out is None:
        out = np.empty(rows.shape)
    if module is not None and b.shape[2] <= 17:
        module.zero_phase(b, a, zi, rows, padlen, out)  # type: ignore[attr-defined]
        return out
    if padlen > 0:
        left = 2 * rows[:, :1] - rows[:, padlen:0:-1]
        right = 2 * rows[:, -1:] - rows[:, -2 : -(padlen + 2) : -1]
        rows = np.concatenate((left, rows, right), axis=1)
    y, start = rows, rows[:, :1]
    for s in range(len(b)):
        y = lfilter(b[s], a[s], y, zi[s] * start)
    end = y[:, -1:]
    for s in range(len(b)):
        y = lfilter(b[s], a[s], y, zi[s] * end, reverse=True)
    out[...] = y[:, padlen : y.shape[1] - padlen]
    return out
