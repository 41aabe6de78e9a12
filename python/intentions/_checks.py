"""Argument checks shared by the environments and the agents: bad input is a ValueError that says
what is wrong and with which argument."""

from __future__ import annotations

import secrets
from typing import Any

import numpy as np

SEED_LIMIT = 2**64


def seed_of(seed: Any, what: str = "seed") -> int:
    """``seed`` as a u64, or a fresh random one when it is None."""
    if seed is None:
        return secrets.randbits(64)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{what}: expected an integer in 0..2**64, got {seed!r}")
    seed = int(seed)
    if not 0 <= seed < SEED_LIMIT:
        raise ValueError(f"{what}: expected an integer in 0..2**64, got {seed}")
    return seed


def real_array(value: Any, what: str) -> np.ndarray:
    """``value`` as a numpy array of real numbers (float or integer, not bool, complex or object)."""
    try:
        array = np.asarray(value)
    except (ValueError, TypeError) as e:
        raise ValueError(f"{what}: not an array of numbers ({e})") from None
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{what}: expected real numbers, got an array of dtype {array.dtype}")
    return array


def dtype_of(dtype: Any) -> np.dtype:
    """float64 or float32, the observation dtypes."""
    try:
        d = np.dtype(dtype)
    except TypeError:
        raise ValueError(f"dtype: expected numpy.float64 or numpy.float32, got {dtype!r}") from None
    if d not in (np.dtype(np.float64), np.dtype(np.float32)):
        raise ValueError(f"dtype: expected numpy.float64 or numpy.float32, got {d}")
    return d


def positive_int(value: Any, what: str) -> int:
    """``value`` as an int ≥ 1."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{what}: expected a positive integer, got {value!r}")
    return int(value)
