"""Gains of the servo-constraint controller: validation and their description in results."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._core.errors import ConfigError

__all__ = ["describe_gains", "gain_matrix"]


def gain_matrix(value: Any, n: int, key: str) -> np.ndarray:
    """A gain as an ``n x n`` matrix: a scalar, a diagonal of ``n`` entries or a matrix."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{key}={value!r} is invalid; expected a number, {n} numbers or a {n}x{n} matrix"
        ) from None
    if a.ndim == 0:
        a = a * np.eye(n)
    elif a.shape == (n,):
        a = np.diag(a)
    elif a.shape != (n, n):
        raise ConfigError(
            f"{key} has shape {a.shape}; expected a scalar, a diagonal of length {n} or a "
            f"{n}x{n} matrix (one entry per coordinate)"
        )
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{key} contains non-finite entries")
    return a


def describe_gains(KP: np.ndarray, KD: np.ndarray, coordinates: tuple[str, ...]) -> dict:
    """Gains for result files: the diagonals when both matrices are exactly diagonal,
    else the full matrices (rows and columns in ``coordinates`` order)."""

    def diagonal(a: np.ndarray) -> bool:
        return not np.count_nonzero(a - np.diag(np.diag(a)))

    diag = diagonal(KP) and diagonal(KD)
    return {
        "KP": np.diag(KP).tolist() if diag else KP.tolist(),
        "KD": np.diag(KD).tolist() if diag else KD.tolist(),
        "form": "diagonal" if diag else "matrix",
        "coordinates": list(coordinates),
    }
