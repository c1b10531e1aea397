"""Shared test inputs."""

import numpy as np


def random_cases(n, seed=7):
    """Random measured states y and reference rows r = [ε*, ψ*, ε̇*, ψ̇*, ε̈*, ψ̈*]."""
    rng = np.random.default_rng(seed)
    y = np.column_stack(
        [
            rng.uniform(-1.2, 1.2, n),
            rng.uniform(-3, 3, n),
            rng.uniform(-1.2, 1.2, n),
            rng.uniform(-2, 2, n),
            rng.uniform(-2, 2, n),
            rng.uniform(-2, 2, n),
        ]
    )
    r = rng.uniform(-1, 1, (n, 6))
    return y, r


def same_run(a, b) -> bool:
    """Whether two ``SimResult``s hold the same states, forces, signals and message, bit for bit."""
    return (
        np.array_equal(a.x, b.x)
        and np.array_equal(a.u, b.u)
        and a.signals.keys() == b.signals.keys()
        and all(np.array_equal(a.signals[k], b.signals[k]) for k in a.signals)
        and a.message == b.message
    )
