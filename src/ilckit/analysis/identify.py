"""Identification of a per-DOF second-order model from one trial (IRLC paper, eq. 38).

    G_c(s) = gain wn^2 / (s^2 + 2 delta wn s + wn^2)

is fitted from the commanded reference (input) to the measured pose (output) of one
trial, per DOF, by bounded least squares on the simulated output error (the model
starts at rest at the first sample; wn in [0.1, 200] rad/s, delta in [0.05, 20], the
static gain in [0.2, 5]). Rotations are expressed as rotation vectors relative to the
reference's first orientation, in the base frame.

As the paper did it (:func:`identify_trial`): "m transfer functions were obtained from the
Cartesian impedance behavior of the robot ... during the initial execution of the
peg-insertion task", each output a component of the pose, each input the same component of
the commanded reference. The impedance alone governs the trial until its first contact, so
the fit uses the samples before the measured external force (less its free-space level at the
trial's start) first exceeds :data:`CONTACT_FORCE` (the whole trial where the log has no wrench,
or none exceeds it), and says which window it used. Besides the per-DOF fits it fits one model per DOF group
(translation x, y, z and rotation rx, ry, rz: the paper reports one model for each), over
the group's excited DOFs together: the *pooled* fits.

A fit reports its quality: the fit error (RMS output error over the RMS output
excursion), the static gain, and the parameters that ended at a bound. A fit is
*flagged* when the trial did not determine it: its input moved less than
:data:`MIN_EXCURSION` in the window (not excited), a parameter lies within 1 % of a bound
(a first-order-like response drives delta to 20, a response the model cannot follow
drives wn to a bound), or its fit error exceeds :data:`FIT_ERROR_LIMIT`. A learning law
must not invert a flagged model (see :class:`ilckit.learning.QLILC`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import linalg, optimize, signal

from ilckit.geometry import DOFS, pose_error_series
from ilckit.trial import CMD_POSE, POSE, WRENCH_EXT, Trial

#: The IRLC paper's identified G_c (eq. 38): (wn [rad/s], delta) of the position and orientation DOFs.
PAPER_GC = ((3.78, 0.64), (2.58, 1.44))
#: Bounds of the fitted parameters: wn [rad/s], delta, static gain.
WN_BOUNDS = (0.1, 200.0)
DELTA_BOUNDS = (0.05, 20.0)
GAIN_BOUNDS = (0.2, 5.0)
#: A fit whose RMS output error exceeds this share of the RMS output excursion is flagged
#: [a second-order model that explains less than 99 % of the output's variance is not the plant].
FIT_ERROR_LIMIT = 0.1
#: A parameter within this relative distance of a bound counts as at the bound.
BOUND_TOLERANCE = 0.01
#: The least input excursion in the window that determines a DOF's model: translation [m], rotation [rad]
#: [ten times a Panda's pose repeatability (0.1 mm) and the rotation a 0.1 mm error makes over a 10 cm
#: tool; below it the response is friction and resolution, not the impedance's second-order behaviour].
MIN_EXCURSION = (1e-3, 1e-2)
#: The measured external force [N] above which a sample is in contact: the fit window ends at the first
#: [above the free-space level of a Franka's external-wrench estimate, a few N from model errors;
#: the peg touching the box shows tens of N; ilckit's simulated free-space trials read 0].
CONTACT_FORCE = 5.0
#: The shortest window [s] a fit is made on [a quarter period of the slowest model the paper found,
#: 2 pi / 2.58 rad/s / 4 = 0.6 s: a shorter window cannot tell wn from delta].
MIN_WINDOW = 0.6
#: The DOF groups the paper reports one model for, and their DOFs.
GROUPS = {"translation": (0, 1, 2), "rotation": (3, 4, 5)}


@dataclasses.dataclass(frozen=True)
class SecondOrderFit:
    """One DOF's fitted model.

    Attributes:
        wn: Natural frequency [rad/s].
        delta: Damping ratio.
        gain: Static gain (1 for an impedance-controlled robot in free space).
        fit_error: RMS output error of the fit divided by the RMS output excursion.
        excited: False if the input barely moved (the fit is then the fallback).
        at_bound: Names of the parameters that ended at a bound of the search
            (``wn``, ``delta``, ``gain``).
        reason: Why a fit was not made, where not the input's excursion (a window too short).
    """

    wn: float
    delta: float
    gain: float
    fit_error: float
    excited: bool
    at_bound: tuple[str, ...] = ()
    reason: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "at_bound", tuple(self.at_bound))  # a JSON list reads back as a tuple

    @property
    def flagged(self) -> bool:
        """True if the data did not determine the model: not excited, a parameter at a bound, or a poor fit."""
        return not self.excited or bool(self.at_bound) or not self.fit_error <= FIT_ERROR_LIMIT

    def problem(self) -> str:
        """Why the fit is flagged or unusable, in a few words ('' for a good fit)."""
        if not self.excited:
            return self.reason or "the input did not move it (not identified)"
        reasons = [f"{name} at its bound" for name in self.at_bound]
        if not self.fit_error <= FIT_ERROR_LIMIT:
            reasons.append(f"fit error {self.fit_error:.2f} > {FIT_ERROR_LIMIT}")
        return ", ".join(reasons)

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) of G_c(s) in descending powers of s."""
        w2 = self.wn**2
        return np.array([self.gain * w2]), np.array([1.0, 2 * self.delta * self.wn, w2])


def zoh_second_order(wn: float, delta: float, gain: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretization (b, a) of G_c in powers of z^-1 (b[0] = 0), as ``scipy.signal.cont2discrete``.

    The same state-space exponential (the companion form ``tf2ss`` builds, ``expm`` of the
    augmented matrix), then the transfer function of the 2-state system in closed form:
    a = (1, -tr A_d, det A_d), b = (0, c b_d, c (a_10 b_0 - a_00 b_1)). Nine times faster
    than ``cont2discrete``, whose ``ss2tf`` forms b as a difference of two determinants near 1
    (relative error up to 1e-7 for slow, lightly damped models; here below 1e-15).
    """
    w2 = wn * wn
    augmented = np.zeros((3, 3))
    augmented[0, 0], augmented[0, 1], augmented[0, 2], augmented[1, 0] = -2 * delta * wn, -w2, 1.0, 1.0
    (a00, a01, b0), (a10, a11, b1), _ = linalg.expm(dt * augmented)
    c1 = gain * w2  # output row (0, gain wn^2)
    return np.array([0.0, c1 * b1, c1 * (a10 * b0 - a00 * b1)]), np.array([1.0, -(a00 + a11), a00 * a11 - a01 * a10])


def simulate_second_order(
    wn: float, delta: float, gain: float, u: np.ndarray, dt: float, *, rest: float | None = None
) -> np.ndarray:
    """ZOH response of G_c to u, starting at rest at the input ``rest`` (default u[0]), (N,)."""
    b, a = zoh_second_order(wn, delta, gain, dt)
    rest = float(u[0]) if rest is None else rest
    return gain * rest + signal.lfilter(b, a, u - rest)


def fit_second_order(
    u: np.ndarray,
    y: np.ndarray,
    dt: float,
    *,
    fit_gain: bool = False,
    fallback: tuple[float, float] = (3.78, 0.64),
    min_excursion: float = 1e-6,
) -> SecondOrderFit:
    """Fit wn, delta (and the gain if asked) of eq. (38) to input u and output y, (N,) each.

    An input that moves less than ``min_excursion`` is not excited: the fit is then the fallback.
    """
    return fit_pooled([(u, y)], dt, fit_gain=fit_gain, fallback=fallback, min_excursion=min_excursion)


def fit_pooled(
    pairs: list[tuple[np.ndarray, np.ndarray]],
    dt: float,
    *,
    fit_gain: bool = False,
    fallback: tuple[float, float] = (3.78, 0.64),
    min_excursion: float = 1e-6,
) -> SecondOrderFit:
    """One model (wn, delta, gain) fitted to several (input, output) pairs at once, e.g. a DOF group's.

    The pairs whose input moves less than ``min_excursion`` say nothing and are left out; with
    none left the fit is the (unexcited) fallback. The fit error is the RMS output error over the
    RMS output excursion of all the pairs fitted.
    """
    # increments from the first sample: the model starts at rest where the robot does, and the gain scales the motion
    used = [(u - u[0], y - y[0]) for u, y in pairs if float(np.ptp(u)) >= min_excursion]
    if not used:
        return SecondOrderFit(fallback[0], fallback[1], 1.0, float("nan"), False)

    def residual(x: np.ndarray) -> np.ndarray:
        wn, delta = np.exp(x[0]), np.exp(x[1])
        gain = x[2] if fit_gain else 1.0
        return np.concatenate([simulate_second_order(wn, delta, gain, u, dt, rest=0.0) - y0 for u, y0 in used])

    lower = [np.log(WN_BOUNDS[0]), np.log(DELTA_BOUNDS[0])] + ([GAIN_BOUNDS[0]] if fit_gain else [])
    upper = [np.log(WN_BOUNDS[1]), np.log(DELTA_BOUNDS[1])] + ([GAIN_BOUNDS[1]] if fit_gain else [])
    # the output error has local minima (an over-damped fit can mimic a slow lag): start from the best point of a
    # grid over wn and delta (the gain, on which the output depends linearly, solved at each) and from the fallback
    starts = [(fallback[0], fallback[1], 1.0), _grid_start(used, dt, fit_gain)]
    result = min(
        (
            optimize.least_squares(
                residual, [np.log(w), np.log(z)] + ([g] if fit_gain else []), bounds=(lower, upper), method="trf"
            )
            for w, z, g in starts
        ),
        key=lambda r: r.cost,
    )
    wn, delta = float(np.exp(result.x[0])), float(np.exp(result.x[1]))
    gain = float(result.x[2]) if fit_gain else 1.0
    outputs = np.concatenate([y0 - y0.mean() for _, y0 in used])
    error = float(np.sqrt(np.mean(result.fun**2)) / max(np.sqrt(np.mean(outputs**2)), 1e-12))
    values = {"wn": (wn, WN_BOUNDS), "delta": (delta, DELTA_BOUNDS)}
    if fit_gain:
        values["gain"] = (gain, GAIN_BOUNDS)
    at_bound = tuple(
        name
        for name, (value, (low, high)) in values.items()
        if value <= low * (1 + BOUND_TOLERANCE) or value >= high * (1 - BOUND_TOLERANCE)
    )
    return SecondOrderFit(wn, delta, gain, error, True, at_bound)


#: The grid the fit starts from: wn [rad/s] and delta, log-spaced inside their bounds.
WN_GRID = np.geomspace(0.3, 60.0, 16)
DELTA_GRID = np.geomspace(0.08, 12.0, 14)


def _grid_start(used: list[tuple[np.ndarray, np.ndarray]], dt: float, fit_gain: bool) -> tuple[float, float, float]:
    """The (wn, delta, gain) of :data:`WN_GRID` x :data:`DELTA_GRID` with the least output error."""
    best, start = math.inf, (WN_GRID[0], DELTA_GRID[0], 1.0)
    for wn in WN_GRID:
        for delta in DELTA_GRID:
            responses = [simulate_second_order(wn, delta, 1.0, u, dt, rest=0.0) for u, _ in used]
            gain = 1.0
            if fit_gain:
                num = sum(float(r @ y0) for r, (_, y0) in zip(responses, used, strict=True))
                den = sum(float(r @ r) for r in responses)
                gain = float(np.clip(num / den, *GAIN_BOUNDS)) if den > 0 else 1.0
            cost = sum(float(np.sum((gain * r - y0) ** 2)) for r, (_, y0) in zip(responses, used, strict=True))
            if cost < best:
                best, start = cost, (float(wn), float(delta), gain)
    return start


@dataclasses.dataclass(frozen=True)
class TrialIdentification:
    """The paper's identification of one trial (:func:`identify_trial`).

    Attributes:
        fits: Per DOF x, y, z, rx, ry, rz.
        pooled: One fit per group (``translation``, ``rotation``) over its excited DOFs.
        window: The fitted span of the trial [s] from its first sample: (start, end).
        contact_at: The time [s] the measured force first exceeded the threshold; None if it never did.
        force_threshold: That threshold [N].
        excursions: Each DOF's input excursion in the window [m, rad].
        source: What the input and output were (``cmd_pose`` or the reference; ``pose``).
        notes: What the reader should know (no wrench in the log, a short window).
        pooled_dofs: The DOFs each pooled fit used (the group's excited ones).
        force_bias: The external force's free-space level removed before the threshold [N] (x, y, z).
    """

    fits: tuple[SecondOrderFit, ...]
    pooled: dict[str, SecondOrderFit]
    window: tuple[float, float]
    contact_at: float | None
    force_threshold: float
    excursions: tuple[float, ...]
    source: dict[str, str]
    notes: tuple[str, ...] = ()
    pooled_dofs: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    force_bias: tuple[float, ...] = (0.0, 0.0, 0.0)

    def rows(self) -> list[dict[str, object]]:
        """``ilckit identify``'s ``fits``: ``{dof, wn, delta, gain, fit_error, flagged}`` per DOF, and more."""
        return [
            {**fit_row(f), "dof": d, "window_s": list(self.window), "excursion": e, "unit": "m" if i < 3 else "rad"}
            for i, (d, f, e) in enumerate(zip(DOFS, self.fits, self.excursions, strict=True))
        ]

    def pooled_rows(self) -> dict[str, dict[str, object]]:
        """``ilckit identify``'s ``pooled``: ``{"translation": {wn, delta, gain, fit_error, flagged, ...}, ...}``."""
        return {
            group: {**fit_row(f), "dofs": list(self.pooled_dofs.get(group, ())), "window_s": list(self.window)}
            for group, f in self.pooled.items()
        }


def fit_row(fit: SecondOrderFit) -> dict[str, object]:
    """One fit as JSON-ready numbers: wn [rad/s], delta, gain, fit_error (each None if not identified), flagged, why."""
    return {
        "wn": fit.wn if fit.excited else None,
        "delta": fit.delta if fit.excited else None,
        "gain": fit.gain if fit.excited else None,
        "fit_error": None if math.isnan(fit.fit_error) else fit.fit_error,
        "flagged": fit.flagged,
        "excited": fit.excited,
        "at_bound": list(fit.at_bound),
        "problem": fit.problem(),
    }


#: The start of a trial whose mean external force is its free-space level (the estimate's bias) [s].
BIAS_WINDOW = 0.1


def contact_window(trial: Trial, force_threshold: float = CONTACT_FORCE) -> tuple[int, float | None, str, np.ndarray]:
    """(samples before the first contact, its time [s] or None, a note, the force bias [N]) of a trial.

    The first contact is the first sample whose measured external force, less its mean over the
    trial's first :data:`BIAS_WINDOW` (the estimate's free-space bias: a payload or model error
    reads a few N on a Franka at rest), exceeds ``force_threshold`` in norm. A trial without a
    wrench is fitted whole. A trial that starts in contact is not one the impedance alone governs.
    """
    n = len(trial.t)
    if WRENCH_EXT not in trial or not trial.metadata.get("has_wrench", True):
        note = "the log has no external wrench: the whole trial is fitted (contact cannot be seen)"
        return n, None, note, np.zeros(3)
    force = np.asarray(trial[WRENCH_EXT])[:, :3]
    head = max(1, min(n, int(round(BIAS_WINDOW / trial.dt)) + 1))
    bias = force[:head].mean(axis=0)
    over = np.flatnonzero(np.linalg.norm(force - bias, axis=1) > force_threshold)
    note = f"the external force's free-space level {np.linalg.norm(bias):.1f} N was removed" if np.any(bias) else ""
    if not over.size:
        return n, None, note, bias
    return int(over[0]), float(trial.t[over[0]] - trial.t[0]), note, bias


def identify_trial(
    trial: Trial,
    *,
    fit_gain: bool = True,
    force_threshold: float = CONTACT_FORCE,
    fallback: tuple[tuple[float, float], tuple[float, float]] = PAPER_GC,
) -> TrialIdentification:
    """The paper's identification of a Cartesian trial: per DOF and pooled per group, before its first contact.

    Input: the commanded pose (``cmd_pose``: a log's commanded columns, else its reference);
    output: the measured pose, both relative to the commanded pose's first sample. The static
    gain is fitted too by default: uncompensated friction and gravity errors make the robot stop
    short of the reference, and a unit-gain fit would then distort wn and delta. A DOF the
    window does not excite keeps the fallback (the paper's G_c), flagged.
    """
    if not force_threshold > 0:
        raise ValueError(f"force_threshold = {force_threshold}: must be > 0 [N]")
    end, contact_at, note, bias = contact_window(trial, force_threshold)
    notes = [note] if note else []
    window = (0.0, float(trial.t[end - 1] - trial.t[0])) if end else (0.0, 0.0)
    start = np.tile(trial[CMD_POSE][:1], (len(trial.t), 1))
    u = pose_error_series(trial[CMD_POSE], start)[:end]
    y = pose_error_series(trial[POSE], start)[:end]
    excursions = tuple(float(np.ptp(u[:, i])) if end else 0.0 for i in range(6))
    force_bias = tuple(float(b) for b in bias)
    if window[1] < MIN_WINDOW:  # nothing to fit: every model is the fallback, flagged with the reason
        reason = f"in contact after {window[1]:.3g} s: the window is shorter than the {MIN_WINDOW} s a fit needs"
        notes.append(f"the trial is {reason} (record a trial that moves in free space first)")
        unfit = [SecondOrderFit(*fallback[i >= 3], 1.0, float("nan"), False, reason=reason) for i in range(6)]
        pooled = {group: unfit[dofs[0]] for group, dofs in GROUPS.items()}
        empty: dict[str, tuple[str, ...]] = {group: () for group in GROUPS}
        return TrialIdentification(
            tuple(unfit), pooled, window, contact_at, force_threshold, excursions, _source(trial), tuple(notes),
            empty, force_bias,
        )  # fmt: skip
    limit = [MIN_EXCURSION[i >= 3] for i in range(6)]
    fits = tuple(
        fit_second_order(
            u[:, i], y[:, i], trial.dt, fit_gain=fit_gain, fallback=fallback[i >= 3], min_excursion=limit[i]
        )
        for i in range(6)
    )
    pooled = {
        group: fit_pooled(
            [(u[:, i], y[:, i]) for i in dofs],
            trial.dt,
            fit_gain=fit_gain,
            fallback=fallback[dofs[0] >= 3],
            min_excursion=limit[dofs[0]],
        )  # fmt: skip
        for group, dofs in GROUPS.items()
    }
    used = {group: tuple(DOFS[i] for i in dofs if excursions[i] >= limit[i]) for group, dofs in GROUPS.items()}
    return TrialIdentification(
        fits, pooled, window, contact_at, force_threshold, excursions, _source(trial), tuple(notes), used, force_bias
    )


def _source(trial: Trial) -> dict[str, str]:
    has_cmd = trial.metadata.get("has_cmd", True)
    return {"input": CMD_POSE if has_cmd else "ref_pose (the log has no commanded pose)", "output": POSE}


def identify_cartesian(
    trial: Trial,
    *,
    fit_gain: bool = True,
    fallback: tuple[tuple[float, float], tuple[float, float]] = PAPER_GC,
) -> list[SecondOrderFit]:
    """Per-DOF fits (x, y, z, rx, ry, rz) of :func:`identify_trial`: before the first contact, flagged where unexcited.

    The fallbacks (the paper's identified values for position and orientation) stand for DOFs
    the trial does not excite.
    """
    return list(identify_trial(trial, fit_gain=fit_gain, fallback=fallback).fits)


def paper_models() -> list[SecondOrderFit]:
    """The IRLC paper's identified G_c for x, y, z, rx, ry, rz (unit gain), as fits."""
    return [SecondOrderFit(*PAPER_GC[0 if i < 3 else 1], 1.0, 0.0, True) for i in range(6)]
