"""Piecewise polynomials in the Crazyflie firmware's ``poly4d`` layout.

A trajectory is up to :data:`MAX_PIECES` pieces; each piece holds, for x, y, z (m) and
yaw (rad), eight ascending coefficients of a degree-7 polynomial in piece-local time
(s). After the last piece the firmware holds the end position, and so does
:meth:`PiecewisePolynomial.evaluate`.
"""

from __future__ import annotations

import csv
import math
import os
from bisect import bisect_right
from dataclasses import dataclass, field
from itertools import accumulate

import numpy as np

from flight.types import FlatState

DEGREE = 7
N_COEFFS = DEGREE + 1
MAX_PIECES = 31  # the firmware's 4096-byte trajectory memory at 132 bytes a piece
N_AXES = 4
MAX_DERIVATIVE = 4

AXIS_NAMES = ("x", "y", "z", "yaw")
CSV_HEADER = ("Duration", *(f"{axis}^{i}" for axis in AXIS_NAMES for i in range(N_COEFFS)))

# d^k/dt^k t^i = _FALLING[k, i] * t^_EXPONENTS[k, i], with _FALLING[k, i] = i!/(i-k)! (0 if k > i).
_FALLING = np.array([[math.perm(i, k) for i in range(N_COEFFS)] for k in range(N_COEFFS)], float)
_EXPONENTS = np.maximum(np.arange(N_COEFFS)[None, :] - np.arange(N_COEFFS)[:, None], 0)
_SAMPLE_FALLING = _FALLING[: MAX_DERIVATIVE + 1]
_SAMPLE_EXPONENTS = _EXPONENTS[: MAX_DERIVATIVE + 1]


def derivative_basis(t_s: np.ndarray | float, derivative: int) -> np.ndarray:
    """Row vectors that map ascending coefficients to a derivative at times ``t_s``.

    Args:
        t_s: piece-local time(s) in s, any shape.
        derivative: order of the time derivative, 0..7.

    Returns:
        Array of shape ``np.shape(t_s) + (8,)``; ``basis @ coeffs`` is the derivative.
    """
    t = np.asarray(t_s, dtype=float)[..., None]
    return _FALLING[derivative] * t ** _EXPONENTS[derivative]


@dataclass(frozen=True)
class Piece:
    """One polynomial piece.

    Attributes:
        duration_s: length of the piece in s (positive).
        coeffs: shape (4, 8), rows x, y, z (m) and yaw (rad), ascending coefficients in
            piece-local time (s).
    """

    duration_s: float
    coeffs: np.ndarray

    def __post_init__(self) -> None:
        duration_s = float(self.duration_s)
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f"Piece duration_s must be finite and positive, got {duration_s}")
        coeffs = np.array(self.coeffs, dtype=float)
        if coeffs.shape != (N_AXES, N_COEFFS):
            raise ValueError(f"Piece coeffs must have shape (4, 8), got {coeffs.shape}")
        if not np.isfinite(coeffs).all():
            raise ValueError("Piece coeffs must be finite")
        coeffs.setflags(write=False)
        object.__setattr__(self, "duration_s", duration_s)
        object.__setattr__(self, "coeffs", coeffs)


@dataclass(frozen=True)
class PiecewisePolynomial:
    """A trajectory of 1..:data:`MAX_PIECES` consecutive pieces starting at t = 0 s."""

    pieces: tuple[Piece, ...]
    _starts_s: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _ends_s: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _coeffs: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pieces = tuple(self.pieces)
        if not 1 <= len(pieces) <= MAX_PIECES:
            raise ValueError(
                f"a trajectory needs 1 to MAX_PIECES={MAX_PIECES} pieces, got {len(pieces)}"
            )
        ends_s = tuple(accumulate(piece.duration_s for piece in pieces))
        coeffs = np.array([piece.coeffs for piece in pieces])
        coeffs.setflags(write=False)
        object.__setattr__(self, "pieces", pieces)
        object.__setattr__(self, "_ends_s", ends_s)
        object.__setattr__(self, "_starts_s", (0.0, *ends_s[:-1]))
        object.__setattr__(self, "_coeffs", coeffs)

    @property
    def duration_s(self) -> float:
        """Total duration in s."""
        return self._ends_s[-1]

    def _locate(self, t_s: float) -> tuple[int, float]:
        """Index of the piece that holds ``0 <= t_s <= duration_s`` and its local time."""
        index = min(bisect_right(self._ends_s, t_s), len(self._ends_s) - 1)
        return index, t_s - self._starts_s[index]

    def evaluate(self, t_s: float, derivative: int = 0) -> np.ndarray:
        """A derivative of [x, y, z, yaw] at time ``t_s``.

        Args:
            t_s: time in s since the start. Before 0 the start values are returned; after
                the end the end position is held with all derivatives zero.
            derivative: 0..4 for position (m, rad), velocity (m/s, rad/s), acceleration,
                jerk and snap.

        Returns:
            Array of shape (4,).
        """
        if not 0 <= derivative <= MAX_DERIVATIVE:
            raise ValueError(f"derivative must be 0..{MAX_DERIVATIVE}, got {derivative}")
        if t_s > self.duration_s:
            if derivative:
                return np.zeros(N_AXES)
            t_s = self.duration_s
        index, local_s = self._locate(max(t_s, 0.0))
        return self._coeffs[index] @ (_FALLING[derivative] * local_s ** _EXPONENTS[derivative])

    def sample(self, t_s: float) -> FlatState:
        """The flat state at ``t_s`` (s), with the same before/after rules as :meth:`evaluate`."""
        if t_s > self.duration_s:
            end = self.evaluate(self.duration_s)
            return FlatState.at_rest(end[:3], float(end[3]))
        index, local_s = self._locate(max(t_s, 0.0))
        values = self._coeffs[index] @ (_SAMPLE_FALLING * local_s**_SAMPLE_EXPONENTS).T
        return FlatState(
            position_m=values[:3, 0],
            velocity_mps=values[:3, 1],
            acceleration_mps2=values[:3, 2],
            jerk_mps3=values[:3, 3],
            yaw_rad=float(values[3, 0]),
            yaw_rate_radps=float(values[3, 1]),
            snap_mps4=values[:3, 4],
            yaw_accel_radps2=float(values[3, 2]),
        )

    def sample_path(self, n: int) -> np.ndarray:
        """[x, y, z, yaw] at ``n`` times spread evenly over [0, duration_s]; shape (n, 4)."""
        if n < 1:
            raise ValueError(f"n must be at least 1, got {n}")
        times_s = np.linspace(0.0, self.duration_s, n)
        index = np.minimum(
            np.searchsorted(self._ends_s, times_s, side="right"), len(self.pieces) - 1
        )
        local_s = times_s - np.asarray(self._starts_s)[index]
        return np.einsum("nak,nk->na", self._coeffs[index], derivative_basis(local_s, 0))

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the trajectory in Crazyswarm's CSV layout (one row per piece, yaw in rad)."""
        with open(path, "w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(CSV_HEADER)
            for piece in self.pieces:
                writer.writerow(
                    [repr(piece.duration_s)] + [repr(c) for c in piece.coeffs.ravel().tolist()]
                )

    @staticmethod
    def from_csv(path: str | os.PathLike[str]) -> PiecewisePolynomial:
        """Read a trajectory written in Crazyswarm's CSV layout.

        Rows and columns in error messages count from 1, the header being row 1.

        Raises:
            ValueError: naming the file, row and column of a wrong header, a cell that is
                not a finite number, a non-positive duration or a piece beyond MAX_PIECES.
        """
        with open(path, newline="") as stream:
            reader = csv.reader(stream)
            header = next(reader, None)
            if header is None:
                raise ValueError(f"{path}: empty file, expected the header {','.join(CSV_HEADER)}")
            _check_header(path, [cell.strip() for cell in header])
            pieces: list[Piece] = []
            for cells in reader:
                if not cells or all(not cell.strip() for cell in cells):
                    continue
                row = reader.line_num
                if len(pieces) == MAX_PIECES:
                    raise ValueError(f"{path}: row {row}: more than MAX_PIECES={MAX_PIECES} pieces")
                pieces.append(_parse_row(path, row, cells))
        if not pieces:
            raise ValueError(f"{path}: no pieces after the header")
        return PiecewisePolynomial(tuple(pieces))


def _check_header(path: str | os.PathLike[str], header: list[str]) -> None:
    for column, (got, expected) in enumerate(zip(header, CSV_HEADER, strict=False), start=1):
        if got != expected:
            raise ValueError(
                f"{path}: row 1, column {column}: expected header {expected!r}, got {got!r}"
            )
    if len(header) != len(CSV_HEADER):
        raise ValueError(
            f"{path}: row 1: expected {len(CSV_HEADER)} header columns, got {len(header)}"
        )


def _parse_row(path: str | os.PathLike[str], row: int, cells: list[str]) -> Piece:
    if len(cells) != len(CSV_HEADER):
        raise ValueError(f"{path}: row {row}: expected {len(CSV_HEADER)} columns, got {len(cells)}")
    values = []
    for column, (cell, name) in enumerate(zip(cells, CSV_HEADER, strict=True), start=1):
        try:
            value = float(cell)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise ValueError(
                f"{path}: row {row}, column {column} ({name}): not a finite number: {cell!r}"
            )
        values.append(value)
    if values[0] <= 0.0:
        raise ValueError(
            f"{path}: row {row}, column 1 (Duration): duration must be positive, got {values[0]}"
        )
    return Piece(values[0], np.reshape(values[1:], (N_AXES, N_COEFFS)))
