"""Tests of planning.polynomial: evaluation, limits and the Crazyswarm CSV format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planning.polynomial import (
    CSV_HEADER,
    MAX_PIECES,
    N_COEFFS,
    Piece,
    PiecewisePolynomial,
    derivative_basis,
)


def _random_trajectory(rng: np.random.Generator, n_pieces: int) -> PiecewisePolynomial:
    return PiecewisePolynomial(
        tuple(
            Piece(float(rng.uniform(0.5, 2.0)), rng.normal(size=(4, N_COEFFS)))
            for _ in range(n_pieces)
        )
    )


def _reference(coeffs: np.ndarray, t_s: float, derivative: int) -> np.ndarray:
    """numpy.polynomial evaluation of each row's derivative."""
    return np.array(
        [
            np.polynomial.polynomial.polyval(t_s, np.polynomial.polynomial.polyder(row, derivative))
            for row in coeffs
        ]
    )


def test_derivative_basis_matches_numpy_polynomial() -> None:
    rng = np.random.default_rng(0)
    coeffs = rng.normal(size=(4, N_COEFFS))
    for derivative in range(N_COEFFS):
        for t_s in (0.0, 0.3, 1.7):
            got = coeffs @ derivative_basis(t_s, derivative)
            np.testing.assert_allclose(got, _reference(coeffs, t_s, derivative), rtol=1e-12)


def test_evaluate_picks_the_piece_and_local_time() -> None:
    rng = np.random.default_rng(1)
    trajectory = _random_trajectory(rng, 3)
    starts = np.cumsum([0.0] + [p.duration_s for p in trajectory.pieces])
    assert trajectory.duration_s == pytest.approx(starts[-1])
    for index, piece in enumerate(trajectory.pieces):
        for fraction in (0.0, 0.4, 0.9):
            t_s = starts[index] + fraction * piece.duration_s
            for derivative in range(5):
                np.testing.assert_allclose(
                    trajectory.evaluate(t_s, derivative),
                    _reference(piece.coeffs, fraction * piece.duration_s, derivative),
                    rtol=1e-10,
                    atol=1e-12,
                )


def test_evaluate_before_start_and_after_end() -> None:
    rng = np.random.default_rng(2)
    trajectory = _random_trajectory(rng, 2)
    last = trajectory.pieces[-1]
    end_position = _reference(last.coeffs, last.duration_s, 0)
    for derivative in range(5):
        np.testing.assert_allclose(
            trajectory.evaluate(-1.0, derivative),
            _reference(trajectory.pieces[0].coeffs, 0.0, derivative),
        )
    np.testing.assert_allclose(trajectory.evaluate(trajectory.duration_s + 5.0), end_position)
    for derivative in range(1, 5):
        np.testing.assert_array_equal(
            trajectory.evaluate(trajectory.duration_s + 0.1, derivative), 0.0
        )
    held = trajectory.sample(trajectory.duration_s + 1.0)
    np.testing.assert_allclose(held.position_m, end_position[:3])
    assert held.yaw_rad == pytest.approx(end_position[3])
    np.testing.assert_array_equal(held.velocity_mps, 0.0)
    np.testing.assert_array_equal(held.acceleration_mps2, 0.0)
    assert held.yaw_rate_radps == 0.0
    with pytest.raises(ValueError, match="derivative"):
        trajectory.evaluate(0.5, 5)


def test_sample_and_end_state_match_evaluate() -> None:
    rng = np.random.default_rng(3)
    trajectory = _random_trajectory(rng, 2)
    t_s = 0.7 * trajectory.duration_s
    state = trajectory.sample(t_s)
    values = np.array([trajectory.evaluate(t_s, k) for k in range(5)])
    np.testing.assert_allclose(state.position_m, values[0, :3])
    np.testing.assert_allclose(state.velocity_mps, values[1, :3])
    np.testing.assert_allclose(state.acceleration_mps2, values[2, :3])
    np.testing.assert_allclose(state.jerk_mps3, values[3, :3])
    np.testing.assert_allclose(state.snap_mps4, values[4, :3])
    assert (state.yaw_rad, state.yaw_rate_radps, state.yaw_accel_radps2) == pytest.approx(
        tuple(values[:3, 3])
    )
    end = trajectory.sample(trajectory.duration_s)
    last = trajectory.pieces[-1]
    np.testing.assert_allclose(end.velocity_mps, _reference(last.coeffs, last.duration_s, 1)[:3])


def test_sample_path_is_even_in_time() -> None:
    rng = np.random.default_rng(4)
    trajectory = _random_trajectory(rng, 3)
    path = trajectory.sample_path(11)
    assert path.shape == (11, 4)
    for row, t_s in zip(path, np.linspace(0.0, trajectory.duration_s, 11), strict=True):
        np.testing.assert_allclose(row, trajectory.evaluate(float(t_s)), rtol=1e-10, atol=1e-12)


def test_piece_validation() -> None:
    with pytest.raises(ValueError, match="shape"):
        Piece(1.0, np.zeros((3, 8)))
    with pytest.raises(ValueError, match="positive"):
        Piece(0.0, np.zeros((4, 8)))
    with pytest.raises(ValueError, match="finite"):
        Piece(1.0, np.full((4, 8), np.nan))


def test_max_pieces_enforced() -> None:
    piece = Piece(0.1, np.zeros((4, 8)))
    assert len(PiecewisePolynomial((piece,) * MAX_PIECES).pieces) == 31
    with pytest.raises(ValueError, match="MAX_PIECES=31"):
        PiecewisePolynomial((piece,) * (MAX_PIECES + 1))
    with pytest.raises(ValueError, match="MAX_PIECES"):
        PiecewisePolynomial(())


def test_csv_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    trajectory = _random_trajectory(rng, 4)
    path = tmp_path / "traj.csv"
    trajectory.to_csv(path)
    assert path.read_text().splitlines()[0] == ",".join(CSV_HEADER)
    assert CSV_HEADER[:2] == ("Duration", "x^0") and CSV_HEADER[-1] == "yaw^7"
    loaded = PiecewisePolynomial.from_csv(path)
    assert len(loaded.pieces) == 4
    for got, expected in zip(loaded.pieces, trajectory.pieces, strict=True):
        assert got.duration_s == expected.duration_s
        np.testing.assert_array_equal(got.coeffs, expected.coeffs)


def _write(path: Path, rows: list[list[str]]) -> Path:
    path.write_text("\n".join(",".join(row) for row in rows) + "\n")
    return path


def _row(duration: str = "1.0") -> list[str]:
    return [duration] + ["0.5"] * 32


def test_csv_errors_name_file_row_and_column(tmp_path: Path) -> None:
    header = list(CSV_HEADER)
    bad_header = header.copy()
    bad_header[10] = "y^9"
    path = _write(tmp_path / "header.csv", [bad_header, _row()])
    with pytest.raises(ValueError, match=r"header\.csv: row 1, column 11: expected header 'y\^1'"):
        PiecewisePolynomial.from_csv(path)

    cells = _row()
    cells[18] = "abc"
    path = _write(tmp_path / "text.csv", [header, _row(), cells])
    with pytest.raises(ValueError, match=r"text\.csv: row 3, column 19 \(z\^1\): not a finite"):
        PiecewisePolynomial.from_csv(path)

    path = _write(tmp_path / "duration.csv", [header, _row("-1")])
    with pytest.raises(ValueError, match=r"duration\.csv: row 2, column 1 \(Duration\)"):
        PiecewisePolynomial.from_csv(path)

    path = _write(tmp_path / "short.csv", [header, _row()[:-1]])
    with pytest.raises(ValueError, match=r"short\.csv: row 2: expected 33 columns, got 32"):
        PiecewisePolynomial.from_csv(path)

    path = _write(tmp_path / "long.csv", [header] + [_row()] * (MAX_PIECES + 1))
    with pytest.raises(ValueError, match=r"long\.csv: row 33: more than MAX_PIECES=31"):
        PiecewisePolynomial.from_csv(path)

    path = _write(tmp_path / "empty.csv", [header])
    with pytest.raises(ValueError, match=r"empty\.csv: no pieces"):
        PiecewisePolynomial.from_csv(path)
