"""Gabor dictionaries adapted to natural-image statistics (paper appendix A2; ``docs/guide/codes.md``)."""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

# Pareto marginals (alpha, beta) of sigma_x, sigma_y, lambda, and the copula factor rho.
PARETO = {"sx": (1.51, 0.13), "sy": (1.66, 0.068), "lam": (2.81, 0.195)}
RHO = 1.25
AMPLITUDE = 0.2


def sample_gabor_parameters(n: int, random_state: int | np.random.Generator = 0) -> dict[str, np.ndarray]:
    """``n`` Gabor parameter sets: one ``z ~ N(0,1)`` each drives ``sx, sy`` (copula loading 1)
    and ``lam`` (loading ``RHO``) through Pareto marginals; ``phi, vphi, x0, y0`` are uniform.
    """
    rng = np.random.default_rng(random_state)
    z = rng.standard_normal(n)
    loads = {"sx": 1.0, "sy": 1.0, "lam": RHO}
    params = {}
    for name, (a, b) in PARETO.items():
        upper = ndtr(-loads[name] * z)  # 1 - Ncdf(load z), accurate in the tail
        params[name] = b * upper ** (-1.0 / a)  # inverse Pareto CDF b (1 - u)^(-1/a)
    params["phi"] = rng.uniform(0.0, 2 * np.pi, n)
    params["vphi"] = rng.uniform(0.0, np.pi, n)
    params["x0"] = rng.uniform(-0.5, 0.5, n)
    params["y0"] = rng.uniform(-0.5, 0.5, n)
    return params


def gabor_functions(side: int, params: dict[str, np.ndarray]) -> np.ndarray:
    """Gabor functions sampled on a ``side x side`` patch: ``(side*side, n)``, pixel ``(i, j)`` at row ``i*side + j``."""
    grid = np.linspace(-0.5, 0.5, side)
    x = np.repeat(grid, side)[:, None] - params["x0"]  # x follows the row index i
    y = np.tile(grid, side)[:, None] - params["y0"]
    cos, sin = np.cos(params["phi"]), np.sin(params["phi"])
    rx = x * cos - y * sin
    ry = x * sin + y * cos
    envelope = np.exp(-0.5 * (rx**2 / params["sx"] ** 2 + ry**2 / params["sy"] ** 2))
    return AMPLITUDE * envelope * np.cos(2 * np.pi * ry / params["lam"] + params["vphi"])


def gabor_dictionary(side: int, n_functions: int, random_state: int = 0) -> np.ndarray:
    """Seeded dictionary ``W`` of ``n_functions`` Gabor functions on a ``side x side`` patch."""
    return gabor_functions(side, sample_gabor_parameters(n_functions, random_state))
