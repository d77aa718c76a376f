"""Analysis of recorded trials: performance index, convergence conditions, identification, metrics."""
