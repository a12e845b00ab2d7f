"""The spring study against a hand-computed answer: on a circle the springs must hold the
roll within the bump travel, which fixes only their sum (a line of feasible pairs)."""

from __future__ import annotations

import pytest

from lapsim.errors import ConfigError
from lapsim.studies.springs import study_springs
from tests.conftest import GRAVITY, circle_path, point_mass_car

M, H, T, BUMP = 1000.0, 0.4, 1.6, 0.08


def _car(*extra):
    return point_mass_car(
        "suspension.spring_rate_front=30 N/mm",
        "suspension.spring_rate_rear=30 N/mm",
        "suspension.roll_centre_height_front=0 m",
        "suspension.roll_centre_height_rear=0 m",
        "suspension.travel=150 mm",
        "suspension.static_travel=70 mm",
        *extra,
    )


def test_least_stiffness_on_a_circle_is_the_line_of_pairs_computed_by_hand():
    # constant ay = mu g, no pitch or downforce: the outer wheels compress by t phi / 2 with
    # phi = m h ay / (K - m g h), K = (k_f + k_r) t^2 / 2; at the bump stop
    # k_f + k_r = 2 (m h ay t / (2 bump) + m g h) / t^2
    ay = 1.2 * GRAVITY
    expected = 2 * (M * H * ay * T / (2 * BUMP) + M * GRAVITY * H) / T**2
    result = study_springs(
        circle_path(40.0), _car(), bounds=((5e3, 60e3), (5e3, 60e3)), grid_points=4, workers=2
    )
    study = result.weights[0]
    assert study.status == "converged", study.message
    assert study.found is not None
    assert study.found.rate_front + study.found.rate_rear == pytest.approx(expected, rel=2e-3)
    assert 0.0 <= study.found.margin < 1e-5
    for g in study.guesses:  # every guess ends on the line, wherever along it
        assert g.found.feasible
        assert g.found.rate_front + g.found.rate_rear == pytest.approx(expected, rel=5e-3)
    # the grid's infeasible pairs are the softer ones
    for e in study.grid:
        assert e.feasible == (e.rate_front + e.rate_rear >= expected)
    assert len(result.evaluations) == 1 + 16 + sum(g.laps for g in study.guesses)


def test_the_lap_time_objective_is_flat_where_the_springs_do_not_change_the_lap():
    # no load sensitivity: the split of the load transfer does not change the grip
    result = study_springs(
        circle_path(40.0),
        _car(),
        objective="lap-time",
        bounds=((25e3, 60e3), (25e3, 60e3)),
        grid_points=3,
        guesses=[(40e3, 40e3)],
    )
    assert result.weights[0].status == "flat"
    assert result.weights[0].found is None


def test_bad_requests_are_named():
    car = _car()
    with pytest.raises(ConfigError, match="no \\[suspension\\]"):
        study_springs(circle_path(40.0), point_mass_car())
    with pytest.raises(ConfigError, match="starting guess"):
        study_springs(circle_path(40.0), car, guesses=[(1e6, 30e3)])
    with pytest.raises(ConfigError, match="weight distribution 0\\.99"):
        study_springs(circle_path(40.0), car, weights=[0.99])
    with pytest.raises(ConfigError, match="front spring bounds"):
        study_springs(circle_path(40.0), car, bounds=((5e4, 1e4), None))


def test_a_stopped_study_says_so_and_keeps_the_best_pair_so_far():
    calls = []

    def stop() -> bool:
        calls.append(1)
        return len(calls) >= 6

    result = study_springs(
        circle_path(40.0),
        _car(),
        bounds=((5e3, 60e3), (5e3, 60e3)),
        grid_points=4,
        workers=1,
        stop=stop,
    )
    study = result.weights[0]
    assert result.status == "interrupted" and study.status == "interrupted"
    assert not study.guesses  # the searches never started
    ran = [e for e in study.grid if e.ran]
    assert 0 < len(ran) < 16
    # one thread: the grid runs in order, softest rear first; its fourth pair (60 / 5 N/mm)
    # is the first feasible one, and the best so far is kept
    feasible = [e for e in ran if e.feasible]
    assert feasible and (feasible[0].rate_front, feasible[0].rate_rear) == (60e3, 5e3)
    assert study.found is min(feasible, key=lambda e: e.rate_front + e.rate_rear)
    assert study.message.startswith("interrupted")
