"""Argument checks shared by the package: shapes, finiteness, positivity."""

from __future__ import annotations

import math

import numpy as np

from wmm.exceptions import InvalidArgumentError


def as_vector(name: str, value: object, size: int) -> np.ndarray:
    """Return ``value`` as a finite float64 vector of length ``size``.

    Args:
        name: Argument name used in the error message.
        value: Array-like input.
        size: Expected length.

    Returns:
        A float64 array of shape ``(size,)``: ``value`` itself when it already is one (callers
        that keep it copy it).

    Raises:
        InvalidArgumentError: If the shape is wrong or an entry is NaN or infinite.
    """
    if (value.__class__ is np.ndarray and value.dtype == np.float64  # the common case, cheaply
            and value.shape == (size,) and math.isfinite(sum(value.tolist()))):
        return value
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected {size} real numbers, got {value!r}") from exc
    if array.shape != (size,):
        raise InvalidArgumentError(
            f"{name}: expected shape ({size},), got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise InvalidArgumentError(f"{name}: expected finite values, got {array}")
    return np.ascontiguousarray(array)


def as_positive_gains(name: str, value: object, size: int) -> np.ndarray:
    """Return diagonal gains given as a scalar or a ``size``-vector, checked positive.

    Args:
        name: Argument name used in the error message.
        value: A scalar or a sequence of ``size`` numbers.
        size: Number of task coordinates.

    Returns:
        A float64 array of shape ``(size,)`` with positive finite entries.

    Raises:
        InvalidArgumentError: If the value is not a scalar or ``size``-vector of positive
            finite numbers.
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(
            f"{name}: expected a positive number or {size} positive numbers, got {value!r}"
        ) from exc
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise InvalidArgumentError(
            f"{name}: expected a scalar or shape ({size},), got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)) or np.any(array <= 0.0):
        raise InvalidArgumentError(f"{name}: expected positive finite gains, got {array}")
    return array


def check_positive(name: str, value: float) -> float:
    """Return ``value`` as a float after checking it is positive and finite.

    Raises:
        InvalidArgumentError: If ``value`` is not a positive finite number.
    """
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected a positive number, got {value!r}") from exc
    if not np.isfinite(number) or number <= 0.0:
        raise InvalidArgumentError(f"{name}: expected a positive finite number, got {value!r}")
    return number
