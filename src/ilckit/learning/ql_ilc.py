"""Linear ILC on the impedance reference: the Q/L law of the IRLC paper's comparison (eqs. 37-40).

    U^{i+1}(z) = Q(z) (U^i(z) + L(z) E^i(z)),   E = Y_R - Y,   L = G~^-1 (1 - H)   (37, 39)

per DOF, with G(z) the ZOH discretization of the second-order G_c(s) (eq. 38) fitted
from the first trial (:mod:`ilckit.analysis.identify`). G(z) = k (z - z1) / ((z - p1)(z - p2))
has a zero z1 near -1; G~ replaces every zero with |z| > ``zero_radius`` by its static gain
(1 - z1), so G~^-1 is a 2-sample-lead FIR with no ringing. H(z) is a first-order high-pass
(cut-off ``h_cutoff_hz``): e^{i+1} = Q (1 - G L) e^i = Q H e^i when G~ = G, so low
frequencies converge fast and high ones slowly. Q(z) is a first-order low-pass at 50 Hz
applied forwards and backwards (no phase lag; magnitude |Q|^2). Criterion (40),
sup |1 - G L| < |Q|^-1, is checked on a frequency grid; the worst margin is reported.

The model G_c comes from ``model``: ``"identified"`` (default) fits it to the first trial
and refuses a fit that is flagged (a parameter at a bound or a fit error above the limit,
:mod:`ilckit.analysis.identify`) or a DOF the trial did not move; ``"paper"`` takes the
paper's G_c (3.78 rad/s, 0.64; 2.58 rad/s, 1.44) for every DOF; ``"identified+paper"``
takes the paper's G_c only for the DOFs whose fit is flagged or not excited, and names
them in every correction's info. Given ``fits`` are checked the same way.

ilckit applies Q to the correction xi_d - xi_R rather than to xi_d itself, so the
zero-phase low-pass never rounds the demonstration; for a smooth xi_R the two agree.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import signal

from ilckit import kernels
from ilckit.analysis.identify import SecondOrderFit, identify_cartesian, paper_models
from ilckit.errors import ConfigError
from ilckit.geometry import DOFS
from ilckit.learning.base import (
    POSE_ARRAYS,
    Correction,
    LearningLaw,
    cartesian_errors,
    matched_denominator,
    offset_reference,
    positive_scalar,
    require_arrays,
)
from ilckit.trial import CMD_POSE, CMD_WRENCH, POSE, REF_POSE, T, Trial


@dataclasses.dataclass(frozen=True)
class QLFilters:
    """One DOF's discrete filters, all as (b, a) in powers of z^-1.

    Attributes:
        plant: G(z), ZOH of G_c(s), with its one-sample delay (b[0] = 0).
        inverse: G~^-1(z) after the lead, as (b, a) in powers of z^-1, applied to e(k + lead).
        lead: Samples of lead of the inverse (the relative degree of G~).
        high_pass: H(z).
        low_pass: Q(z) (one pass; the law applies it forwards and backwards).
    """

    plant: tuple[np.ndarray, np.ndarray]
    inverse: tuple[np.ndarray, np.ndarray]
    lead: int
    high_pass: tuple[np.ndarray, np.ndarray]
    low_pass: tuple[np.ndarray, np.ndarray]

    @property
    def complement(self) -> tuple[np.ndarray, np.ndarray]:
        """1 - H(z) as (b, a): what L passes of the error (eq. 39), a first-order low-pass with H's pole."""
        b, a = self.high_pass
        return a - b, a

    def steady_state(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(b, a, zi) of the filter ``name``: "inverse", "complement" or "low_pass", designed once.

        ``a`` is padded to the length of ``b``; ``zi`` is the filter's state in steady state
        for a unit input (``lfilter_zi``).
        """
        cache = self.__dict__.setdefault("_steady", {})  # frozen: a cache beside the fields
        if name not in cache:
            b, a = getattr(self, name)
            b = np.asarray(b, dtype=float)
            a = matched_denominator(b, np.asarray(a, dtype=float))
            cache[name] = b, a, signal.lfilter_zi(b, a)
        return cache[name]


def design_filters(
    fit: SecondOrderFit, dt: float, *, h_cutoff_hz: float, q_cutoff_hz: float, zero_radius: float
) -> QLFilters:
    """G(z), G~^-1, H(z) and Q(z) of one DOF (see the module docstring)."""
    num, den = fit.transfer_function()
    b_full, a, _ = signal.cont2discrete((num, den), dt, method="zoh")
    b_full, a = np.ravel(b_full), np.ravel(a)  # powers of z^-1; b_full[0] = 0 is G's delay
    b = np.trim_zeros(b_full, "f")
    zeros = np.roots(b) if len(b) > 1 else np.array([])
    kept = zeros[np.abs(zeros) <= zero_radius]
    gain = b[0] * np.prod([1 - z for z in zeros if abs(z) > zero_radius]).real
    num_tilde = gain * np.real(np.poly(kept)) if kept.size else np.array([gain])
    lead = (len(a) - 1) - (len(num_tilde) - 1)
    # G~ = z^-lead N~(z^-1) / A(z^-1)  ->  G~^-1 e(k) = [A / N~] e(k + lead), stable: |kept zeros| <= radius < 1
    inverse = (a / num_tilde[0], num_tilde / num_tilde[0])
    ah = np.exp(-2 * np.pi * h_cutoff_hz * dt)
    high_pass = ((1 + ah) / 2 * np.array([1.0, -1.0]), np.array([1.0, -ah]))
    aq = np.exp(-2 * np.pi * q_cutoff_hz * dt)
    low_pass = (np.array([1 - aq]), np.array([1.0, -aq]))
    return QLFilters(plant=(b_full, a), inverse=inverse, lead=lead, high_pass=high_pass, low_pass=low_pass)


def apply_inverses(filters: list[QLFilters], error: np.ndarray) -> np.ndarray:
    """G~^-1 e per DOF: each row of ``error`` (dof, N) advanced by its lead, through its A / N~.

    The last ``lead`` samples of each row hold (no measured error ahead of them). All rows
    go through one filter call, their coefficients padded with zeros to a common length.
    """
    n = error.shape[1]
    b, a, zi = inverse_bank(filters)
    leads = [f.lead for f in filters]
    out = np.empty_like(error)
    # before the trial the error is taken as held at e[0] (steady state), not zero: zero initial
    # conditions would treat an initial error as a step, which the inverse turns into a spike at t = 0.
    # The error held after the trial would only shape the last `lead` samples, which hold instead.
    if len(set(leads)) == 1:  # one lead for every DOF: the filter reads the error in place
        lead = leads[0]
        kernels.lfilter(b, a, error[:, lead:], zi * error[:, lead : lead + 1], out=out[:, : n - lead])
    else:  # the rows advanced one by one, then one filter call (the rows side by side run faster)
        advanced = np.empty_like(error)
        for i, lead in enumerate(leads):
            advanced[i, : n - lead], advanced[i, n - lead :] = error[i, lead:], error[i, -1]
        kernels.lfilter(b, a, advanced, zi * advanced[:, :1], out=out)
    for i, lead in enumerate(leads):
        if lead:
            out[i, n - lead :] = out[i, n - lead - 1]
    return out


def inverse_bank(filters: list[QLFilters]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every DOF's G~^-1 as rows (b, a, zi) zero-padded to one length, zi for a unit input; designed once."""
    cache = filters[0].__dict__.setdefault("_bank", {})  # beside the first DOF's filters (frozen dataclass)
    key = tuple(id(f) for f in filters)
    if key not in cache:
        designs = [f.steady_state("inverse") for f in filters]
        taps = max(len(b) for b, _, _ in designs)
        bank = np.zeros((3, len(filters), taps))
        for i, (b, a, zi) in enumerate(designs):
            bank[0, i, : len(b)], bank[1, i, : len(a)], bank[2, i, : len(zi)] = b, a, zi
        cache.clear()
        cache[key] = bank[0], bank[1], bank[2, :, : taps - 1]
    return cache[key]


#: The Q/L ILC's defaults: the H(z) cut-off, the paper's 50 Hz Q(z), the zero radius.
DEFAULTS: dict[str, float] = {"h_cutoff_hz": 2.0, "q_cutoff_hz": 50.0, "zero_radius": 0.9}


class QLILC(LearningLaw):
    """The IRLC paper's alternative ILC, acting on the impedance reference per DOF.

    Args:
        h_cutoff_hz: Cut-off of the high-pass H(z) [Hz] (sets the convergence rate).
        q_cutoff_hz: Cut-off of the low-pass Q(z) [Hz] (paper: 50 Hz).
        zero_radius: Zeros of G(z) beyond this radius are replaced by their static gain.
        fits: Per-DOF models (x, y, z, rx, ry, rz); by default identified from the first trial.
        model: Where G_c comes from: ``"identified"``, ``"paper"`` or ``"identified+paper"``
            (see the module docstring).
    """

    name = "ilc"
    MODELS = ("identified", "paper", "identified+paper")

    def __init__(
        self,
        *,
        h_cutoff_hz: float = DEFAULTS["h_cutoff_hz"],
        q_cutoff_hz: float = DEFAULTS["q_cutoff_hz"],
        zero_radius: float = DEFAULTS["zero_radius"],
        fits: list[SecondOrderFit] | None = None,
        model: str = "identified",
    ) -> None:
        self.h_cutoff_hz = positive_scalar("h_cutoff_hz", h_cutoff_hz)
        self.q_cutoff_hz = positive_scalar("q_cutoff_hz", q_cutoff_hz)
        self.zero_radius = positive_scalar("zero_radius", zero_radius)
        if model not in self.MODELS:
            raise ConfigError(f"Q/L ILC: model = {model!r}; choose one of {', '.join(self.MODELS)}")
        self.model = model
        self.replaced: list[str] = []  # DOFs whose flagged fit the paper's G_c replaced
        if model == "paper":
            if fits is not None:
                raise ConfigError("Q/L ILC: model 'paper' takes the paper's G_c; give fits or model 'paper', not both")
            fits = paper_models()
        #: the models as identified (given or fitted), before the paper's G_c replaced any: what a state keeps
        self.identified: list[SecondOrderFit] | None = None
        if fits is not None:
            if len(fits) != 6:
                raise ConfigError(f"Q/L ILC needs 6 per-DOF models, got {len(fits)}")
            self.identified = None if model == "paper" else list(fits)
            fits = self._checked(list(fits))
        self.fits = fits
        self._identified = fits is None
        self.filters: list[QLFilters] | None = None
        self.dt: float | None = None
        self._margins: list[float] | None = None  # criterion() of the designed filters

    def _checked(self, fits: list[SecondOrderFit]) -> list[SecondOrderFit]:
        """Refuse flagged or unexcited models, or (``identified+paper``) replace them by the paper's G_c."""
        names = DOFS
        bad = [i for i, f in enumerate(fits) if f.flagged or not f.excited]
        if bad and self.model == "identified":
            detail = "; ".join(f"{names[i]}: {fits[i].problem()}" for i in bad)
            raise ConfigError(
                f"Q/L ILC: the identified model cannot be trusted ({detail}); identify it from a trial that moves "
                "every DOF (ilckit calibrate shows one), or choose model 'paper' (the paper's G_c for every DOF) "
                "or 'identified+paper' (the paper's G_c for these DOFs only)"
            )
        paper = paper_models()
        self.replaced = [names[i] for i in bad]
        return [paper[i] if i in bad else f for i, f in enumerate(fits)]

    def settings(self) -> dict[str, object]:
        """The law's parameters and the identified models, JSON-ready."""
        return {
            "method": self.name,
            "h_cutoff_hz": self.h_cutoff_hz,
            "q_cutoff_hz": self.q_cutoff_hz,
            "zero_radius": self.zero_radius,
            "model": self.model,
            "paper_model_for": list(self.replaced),
            # as identified (the paper's G_c named in paper_model_for stands in for those DOFs), else the models used
            "identified": None
            if self.fits is None
            else [dataclasses.asdict(f) for f in (self.identified if self.identified is not None else self.fits)],
        }

    def reset(self) -> None:
        """Forget a model identified from an earlier session's first trial (given fits are kept)."""
        if self._identified:
            self.fits, self.filters, self.dt, self._margins = None, None, None, None
            self.replaced, self.identified = [], None

    def design(self, dt: float) -> None:
        """Design the per-DOF filters for sample period ``dt`` from :attr:`fits`."""
        if self.fits is None:
            raise ConfigError("Q/L ILC: no model yet; call update on a first trial or pass fits")
        if self.q_cutoff_hz >= 0.5 / dt:
            raise ConfigError(f"q_cutoff_hz {self.q_cutoff_hz} Hz must be below the Nyquist frequency {0.5 / dt} Hz")
        self.dt, self._margins = dt, None
        self.filters = [
            design_filters(
                f, dt, h_cutoff_hz=self.h_cutoff_hz, q_cutoff_hz=self.q_cutoff_hz, zero_radius=self.zero_radius
            )
            for f in self.fits
        ]

    def update(self, trial: Trial) -> Correction:
        """Eq. (37) per DOF on the reference offset xi_d - xi_R."""
        needed = (T, POSE, REF_POSE, CMD_POSE, CMD_WRENCH)
        first = self.fits is None  # the identification needs the checked poses; later, ql_correction checks them
        require_arrays(trial, needed, self.name, checked=() if first else POSE_ARRAYS)
        if first:
            self.identified = identify_cartesian(trial)
            self.fits = self._checked(self.identified)
        if self.filters is None or self.dt != trial.dt:
            self.design(trial.dt)
        assert self.filters is not None
        ref, cmd = trial[REF_POSE], trial[CMD_POSE]
        padlen = min(6, len(ref) - 1)  # scipy's filtfilt: odd padding of 3 * max(len(a), len(b)) samples
        complement = self.filters[0].steady_state("complement")  # (1 - H) e, in steady state for e[0]
        low_pass = self.filters[0].steady_state("low_pass")  # H and Q are the same for every DOF
        leads = [f.lead for f in self.filters]
        bank = inverse_bank(self.filters)
        new = kernels.ql_correction(ref, trial[POSE], cmd, complement, bank, leads, low_pass, padlen)
        if new is None:  # the lines below are what ql_correction computes (None: not compiled, or a NaN)
            error, offset = cartesian_errors(trial, needed, self.name)  # checked; per DOF in rows
            error = kernels.lfilter(complement[0], complement[1], error, complement[2] * error[:, :1], out=error)
            raw = apply_inverses(self.filters, error)
            raw += offset
            new = np.empty(raw.shape[::-1])
            kernels.zero_phase(kernels.cascade([low_pass]), raw, padlen, out=new.T)  # Q forwards and backwards
        reference, step, _ = offset_reference(trial.t, ref, new, trial[CMD_WRENCH], against=cmd)
        if self._margins is None:
            self._margins = self.criterion()
        info: dict[str, object] = {"criterion_margin": list(self._margins)}
        if self.replaced:
            info["paper_model_for"] = list(self.replaced)
        return Correction(reference=reference, step=step, kind="reference", info=info)

    def criterion(self, plant: list[SecondOrderFit] | None = None, points: int = 4000) -> list[float]:
        """Worst margin of eq. (40) per DOF: min over w of |Q|^-1 - |1 - G L| (> 0 holds).

        Args:
            plant: The true per-DOF plants to check against; by default the law's own models.
            points: Frequency grid size up to Nyquist.
        """
        if self.filters is None or self.dt is None:
            raise ConfigError("Q/L ILC: identify the model first (call update on a trial, or pass fits and design)")
        freqs = np.linspace(1e-3, 0.5 / self.dt, points)
        z = np.exp(2j * np.pi * freqs * self.dt)
        margins = []
        for i, f in enumerate(self.filters):
            b, a = f.plant
            if plant is not None:
                b, a, _ = signal.cont2discrete(plant[i].transfer_function(), self.dt, method="zoh")
                b = np.ravel(b)  # keep the leading zero: it is G's one-sample delay
            g = np.polyval(b[::-1], 1 / z) / np.polyval(np.ravel(a)[::-1], 1 / z)
            h = np.polyval(f.high_pass[0][::-1], 1 / z) / np.polyval(f.high_pass[1][::-1], 1 / z)
            inv = z**f.lead * np.polyval(f.inverse[0][::-1], 1 / z) / np.polyval(f.inverse[1][::-1], 1 / z)
            q = np.abs(np.polyval(f.low_pass[0][::-1], 1 / z) / np.polyval(f.low_pass[1][::-1], 1 / z)) ** 2
            margins.append(float(np.min(1 / q - np.abs(1 - g * inv * (1 - h)))))
        return margins
