"""Norm-optimal ILC, a baseline for fair comparisons.

The lifted-form minimizer of J = we ||e^{i+1}||^2 + wu ||u^{i+1}||^2 + wd ||u^{i+1} - u^i||^2
with e^{i+1} = e^i - s G (u^{i+1} - u^i), i.e. (we G^T G + (wu + wd) I) du = we s G^T e^i - wu
u^i, for a linear plant model G (lower-triangular Toeplitz of its impulse response). ilckit
never forms G. Compiled, it solves the problem exactly as the finite-horizon LQ problem it is
for G's state-space model from a zero state (a backward Riccati recursion, once per model and
trial length, then a backward and a forward pass per update: O(N) per DOF). The reference path
applies G and G^T as causal and anti-causal filters and solves by conjugate gradients; where |G|
spans more than a decade against wu + wd (an identified Cartesian model: |G| = 1 at low
frequency), the normal matrix is ill-conditioned and the gradients are preconditioned by its
circulant approximation, the filter 1 / (we |G(e^{jw})|^2 + wu + wd) applied by FFT: 29 instead
of 372 iterations on a 10 s trial.

On the reference offset, the joint command offset r or the feedforward u_ILC (:mod:`ilckit.learning.targets`).
"""

from __future__ import annotations

import numpy as np
from scipy import fft, signal
from scipy.sparse.linalg import LinearOperator, cg

from ilckit import kernels
from ilckit.analysis.discretize import zoh_model
from ilckit.analysis.identify import identify_cartesian
from ilckit.errors import ConfigError, SolverError
from ilckit.learning.base import POSE_ARRAYS, Correction, LearningLaw, require_arrays
from ilckit.learning.targets import CARTESIAN_INPUTS, TARGETS, correction, inputs
from ilckit.trial import Trial

#: Norm-optimal ILC preconditions its solve when we |G|^2 + wu + wd varies more than this over frequency.
PRECONDITION_ABOVE = 10.0


def state_space(model: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(A, B, C, D) of a discrete (b, a) in powers of z^-1, controllable canonical form.

    G(z) = D + C (zI - A)^-1 B with A's first row -a[1:] / a[0], ones below the diagonal,
    B = e_1, C = (b[1:] - D a[1:]) / a[0] and D = b[0] / a[0]. At least one state (a constant
    gain gets a zero one).
    """
    b, a = (np.atleast_1d(np.asarray(x, dtype=float)) for x in model)
    n = max(len(a), len(b), 2) - 1
    b, a = np.concatenate([b, np.zeros(n + 1 - len(b))]) / a[0], np.concatenate([a, np.zeros(n + 1 - len(a))]) / a[0]
    d = float(b[0])
    matrix = np.zeros((n, n))
    matrix[0] = -a[1:]
    matrix[1:, :-1] = np.eye(n - 1)
    return matrix, np.eye(n)[0], b[1:] - d * a[1:], d


class NormOptimalILC(LearningLaw):
    """Norm-optimal ILC in lifted form for per-DOF linear discrete plant models.

    On an exact model the error contracts by wd / (|G(e^{jw})|^2 + wd) per iteration at each
    frequency (with wu = 0): wd sets how far up in frequency the law learns, and keeps the
    normal equations well conditioned.

    Args:
        models: Per-DOF discrete plants (b, a) in powers of z^-1 (a delay is part of b), mapping
            the chosen input to the output whose error is e; None identifies them from the
            first trial (second-order fits, ZOH; ``target="reference"`` only).
        weight_error: we > 0.
        weight_input: wu >= 0 (pulls the input towards zero).
        weight_change: wd >= 0 (penalizes the change from one trial to the next).
        target: As for :class:`PTypeILC`.
        tol: Relative residual of the conjugate-gradient solve.
    """

    name = "norm-optimal"

    def __init__(
        self,
        models: list[tuple[np.ndarray, np.ndarray]] | None = None,
        *,
        weight_error: float = 1.0,
        weight_input: float = 0.0,
        weight_change: float = 1e-3,
        target: str = "reference",
        tol: float = 1e-8,
    ) -> None:
        if target not in TARGETS:
            raise ConfigError(f"target = {target!r}; choose one of {', '.join(TARGETS)}")
        if not weight_error > 0 or weight_input < 0 or weight_change < 0 or weight_input + weight_change <= 0:
            raise ConfigError(
                "norm-optimal weights: need weight_error > 0, weight_input >= 0, weight_change >= 0, and wu + wd > 0"
            )
        self.models = (
            None
            if models is None
            else [(np.atleast_1d(np.asarray(b, float)), np.atleast_1d(np.asarray(a, float))) for b, a in models]
        )
        self._identified = models is None
        self.we, self.wu, self.wd = float(weight_error), float(weight_input), float(weight_change)
        self.target, self.tol = target, tol
        self._spectra: dict[tuple[bytes, bytes, int, float, float], tuple[int, np.ndarray] | None] = {}
        self._gains: dict[tuple[object, ...], dict[str, np.ndarray] | None] = {}  # the Riccati feedback

    def settings(self) -> dict[str, object]:
        """The law's parameters, JSON-ready."""
        return {
            "method": self.name,
            "weight_error": self.we,
            "weight_input": self.wu,
            "weight_change": self.wd,
            "target": self.target,
        }

    def reset(self) -> None:
        """Forget models identified from an earlier session's first trial (given models are kept)."""
        if self._identified:
            self.models = None

    @staticmethod
    def apply(model: tuple[np.ndarray, np.ndarray], x: np.ndarray, *, transpose: bool = False) -> np.ndarray:
        """G x (causal filter) or G^T x (the same filter run backwards in time)."""
        b, a = model
        if transpose:
            return signal.lfilter(b, a, x[::-1])[::-1]
        return signal.lfilter(b, a, x)

    def preconditioner(self, model: tuple[np.ndarray, np.ndarray], samples: int) -> LinearOperator | None:
        """The circulant approximation's inverse, x -> IFFT(FFT(x) / (we |G|^2 + wu + wd)); None if not needed.

        Not needed (plain conjugate gradients converge in a few iterations) when the diagonal
        we |G|^2 + wu + wd varies by less than ``PRECONDITION_ABOVE`` over frequency.
        """
        b, a = model
        key = (b.tobytes(), a.tobytes(), samples, self.we, self.wu + self.wd)
        if key not in self._spectra:
            length = fft.next_fast_len(samples, real=True)
            diagonal = self.we * np.abs(fft.rfft(b, length) / fft.rfft(a, length)) ** 2 + (self.wu + self.wd)
            needed = diagonal.max() > PRECONDITION_ABOVE * diagonal.min()
            self._spectra[key] = (length, 1.0 / diagonal) if needed else None
        spectrum = self._spectra[key]
        if spectrum is None:
            return None
        length, inverse = spectrum

        def matvec(x: np.ndarray) -> np.ndarray:
            return fft.irfft(fft.rfft(x, length) * inverse, length)[:samples]

        return LinearOperator((samples, samples), matvec=matvec, dtype=float)

    def update(self, trial: Trial) -> Correction:
        """Solve the lifted normal equations per DOF."""
        if self.target == "reference" and self.models is not None and len(self.models) == 6 and kernels.compiled():
            # the whole update in one compiled pass each way over the poses (which it checks for NaN)
            require_arrays(trial, CARTESIAN_INPUTS, "ilc baseline", checked=POSE_ARRAYS)
            bank = self._riccati(len(trial.t))
            u_new = None if bank is None else kernels.norm_optimal_reference(trial, bank, self.we, self.wu)
            if u_new is not None:
                return correction(trial, self.target, u_new, u_new, {"solver": "riccati"})
        u, e, s = inputs(trial, self.target)
        if self.models is None:
            if self.target != "reference":
                raise ConfigError("norm-optimal: joint targets need models (e.g. from the controller's gains)")
            self.models = [zoh_model(fit.transfer_function(), trial.dt) for fit in identify_cartesian(trial)]
        if len(self.models) != u.shape[1]:
            raise ConfigError(f"norm-optimal: {len(self.models)} models for {u.shape[1]} DOFs")
        samples = len(u)
        du = np.empty_like(u)
        iterations = []
        bank = self._riccati(samples) if kernels.compiled() else None
        if bank is not None:  # the exact solution, compiled (see _riccati)
            u_new = kernels.riccati_solve(bank, self.we, self.wu, e, u, sign=s, total=True)
            return correction(trial, self.target, u_new, u, {"solver": "riccati"})
        for i, model in enumerate(self.models):

            def matvec(x: np.ndarray, model: tuple[np.ndarray, np.ndarray] = model) -> np.ndarray:
                return self.we * self.apply(model, self.apply(model, x), transpose=True) + (self.wu + self.wd) * x

            operator = LinearOperator((samples, samples), matvec=matvec, dtype=float)
            rhs = self.we * s * self.apply(model, e[:, i], transpose=True) - self.wu * u[:, i]
            count = [0]

            def tick(_x: np.ndarray, count: list[int] = count) -> None:
                count[0] += 1

            solution, status = cg(
                operator, rhs, rtol=self.tol, maxiter=20 * samples, M=self.preconditioner(model, samples), callback=tick
            )
            if status != 0:
                raise SolverError(f"norm-optimal: the solve for DOF {i} did not converge; raise weight_change")
            du[:, i] = solution
            iterations.append(count[0])
        return correction(trial, self.target, u + du, u, {"solver": "cg", "cg_iterations": iterations})

    def _riccati(self, samples: int) -> dict[str, np.ndarray] | None:
        """The Riccati feedback of every DOF's model for this trial length (None if the orders differ).

        The lifted problem is a finite-horizon LQ problem for the plant's state-space model from a
        zero state: a backward Riccati recursion gives the feedback K_k (it depends on the models,
        the weights and N only, so it is computed once), a backward pass the feedforward of this
        trial and a forward pass du (:func:`ilckit.kernels.riccati_solve`). The result is the exact
        solution of the normal equations (tested against the dense solve), which the conjugate
        gradients of the reference path reach to their tolerance.
        """
        assert self.models is not None
        key = (tuple(b.tobytes() + b"/" + a.tobytes() for b, a in self.models), samples, self.we, self.wu, self.wd)
        if key not in self._gains:
            realizations = [state_space(model) for model in self.models]
            self._gains = {key: kernels.riccati_bank(realizations, self.we, self.wu + self.wd, samples)}
        return self._gains[key]
