"""The Schur-complement bundle solver against a dense least-squares solution."""

from __future__ import annotations

import numpy as np

from estimator.calibration.bundle import GaussianPriors, solve_bundle


def test_linear_bundle_matches_dense_least_squares() -> None:
    rng = np.random.default_rng(0)
    n_frames, m, p, n_glob = 30, 6, 2, 3
    a = rng.normal(size=(n_frames, m, p))
    b = rng.normal(size=(n_frames, m, n_glob))
    y = rng.normal(size=(n_frames, m))
    sd_g = np.array([0.5, np.inf, 2.0])
    sd_x = np.array([np.inf, 1.5])

    def residuals(g: np.ndarray, x: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.einsum("fmp,fp->fm", a, x) + b @ g - y
        return out

    def linearise(g: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return residuals(g, x), b, a

    big = np.full(p, 1e6)
    fit = solve_bundle(residuals, linearise, np.zeros(n_glob), np.zeros((n_frames, p)), -big,
                       big, GaussianPriors(np.zeros(n_glob), sd_g, sd_x))
    # the same problem as one dense system, priors as extra rows
    rows = n_frames * m
    dense = np.zeros((rows, n_glob + n_frames * p))
    for f in range(n_frames):
        dense[f * m:(f + 1) * m, :n_glob] = b[f]
        dense[f * m:(f + 1) * m, n_glob + f * p:n_glob + (f + 1) * p] = a[f]
    prior = np.diag(np.concatenate([1 / sd_g, np.tile(1 / sd_x, n_frames)]))
    system = np.vstack([dense, prior])
    target = np.concatenate([y.ravel(), np.zeros(n_glob + n_frames * p)])
    solution = np.linalg.lstsq(system, target, rcond=None)[0]
    np.testing.assert_allclose(fit.globals, solution[:n_glob], atol=1e-6)
    np.testing.assert_allclose(fit.states.ravel(), solution[n_glob:], atol=1e-6)
    assert fit.status == 0
    # the eliminated information is the inverse of the dense covariance's global block
    cov = np.linalg.inv(system.T @ system)[:n_glob, :n_glob]
    np.testing.assert_allclose(np.linalg.inv(fit.information), cov, rtol=1e-6, atol=1e-9)


def test_bounds_hold_the_states() -> None:
    """A state pushed beyond its bound stays on it while the others are solved."""
    y = np.array([[3.0, 0.5]])  # wants x = (3, 0.5) but x0 ≤ 1

    def residuals(g: np.ndarray, x: np.ndarray) -> np.ndarray:
        out: np.ndarray = x + g[0] * 0.0 - y
        return out

    def linearise(g: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return residuals(g, x), np.zeros((1, 2, 1)), np.eye(2)[None]

    fit = solve_bundle(residuals, linearise, np.zeros(1), np.zeros((1, 2)), np.array([0.0, 0.0]),
                       np.array([1.0, 1.0]), GaussianPriors(np.zeros(1), np.ones(1),
                                                            np.full(2, np.inf)))
    np.testing.assert_allclose(fit.states, [[1.0, 0.5]], atol=1e-5)
