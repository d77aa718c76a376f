"""Trial metrics: row norms and force changes."""

from __future__ import annotations

import numpy as np
import pytest

from ilckit.analysis.metrics import force_change, row_norms
from ilckit.trial import Trial


@pytest.mark.parametrize("columns", [1, 3, 6, 7])
def test_row_norms_are_numpys_to_the_bit(columns: int) -> None:
    rng = np.random.default_rng(columns)
    values = rng.normal(size=(1000, columns)) * 10.0 ** rng.uniform(-8, 8, (1000, columns))
    assert np.array_equal(row_norms(values), np.linalg.norm(values, axis=1))


def test_force_change_takes_a_trial_or_its_input_force() -> None:
    rng = np.random.default_rng(0)

    def trial(force: np.ndarray) -> Trial:
        zeros = np.zeros((len(force), 7))
        return Trial(
            {"t": np.arange(len(force)) * 1e-3, "q": zeros, "qd": zeros, "tau": zeros, "term_force": force}, {}
        )

    before, after = rng.normal(size=(50, 6)), rng.normal(size=(50, 6))
    expected = np.sqrt(((after - before) ** 2).sum(axis=1))
    np.testing.assert_allclose(force_change(trial(before), trial(after)), expected, rtol=1e-15)
    assert np.array_equal(force_change(before, trial(after)), force_change(trial(before), trial(after)))
