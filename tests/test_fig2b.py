"""Paper Fig. 2(b): the misfit of the fractional drop trajectory against the linear one."""

from __future__ import annotations

import numpy as np

from fode.contact.laws import LinearSpringDashpot
from fode.contact.rebound import bouncing_trajectory
from fode.reproduce.rebound import GAP0, GRAVITY, MASS, V0, fig2b_misfit, linear_drop_gap

K, C, T_END = 5000.0, 0.4, 0.3


def test_closed_form_linear_drop_matches_numerical_rebounds():
    """The closed-form linear trajectory against `bouncing_trajectory` (ODE per contact)."""
    grid = np.linspace(0.0, T_END, 2000)
    num = bouncing_trajectory(
        LinearSpringDashpot(K, C), MASS, GAP0, V0, GRAVITY, t_end=T_END, steps=400
    ).gap_at(grid)
    exact = linear_drop_gap(K, C, MASS, GAP0, V0, GRAVITY, grid)
    assert np.sqrt(np.mean((num - exact) ** 2)) / GAP0 < 2e-3
    # first impact in closed form: free fall from GAP0 with downward speed V0
    s = (-V0 + np.sqrt(V0**2 + 2 * GRAVITY * GAP0)) / GRAVITY
    assert abs(linear_drop_gap(K, C, MASS, GAP0, V0, GRAVITY, np.array([0.0, s]))[1]) < 1e-12


def test_pure_spring_bounces_back_to_the_plate_speed():
    """c = 0: each contact is a half-oscillation about mg/k; leaving speed = impact speed, so
    the second apex equals the height reached with the impact speed v: v^2 / (2 g)."""
    v = V0 + GRAVITY * (-V0 + np.sqrt(V0**2 + 2 * GRAVITY * GAP0)) / GRAVITY
    grid = np.linspace(0.0, T_END, 20001)
    gap = linear_drop_gap(K, 0.0, MASS, GAP0, V0, GRAVITY, grid)
    late = grid > 0.1
    assert abs(gap[late].max() - v**2 / (2 * GRAVITY)) < 1e-6


def test_misfit_at_alpha_zero_is_the_spring_against_linear_difference():
    """alpha = 0 is the pure spring: the numerical fractional run against the closed form."""
    res = fig2b_misfit([(K, C)], [0.0], t_end=T_END, steps=100, max_steps=1000)[(K, C)]
    grid = np.linspace(0.0, T_END, 3000)
    ref = (
        np.sqrt(
            np.mean(
                (
                    linear_drop_gap(K, 0.0, MASS, GAP0, V0, GRAVITY, grid)
                    - linear_drop_gap(K, C, MASS, GAP0, V0, GRAVITY, grid)
                )
                ** 2
            )
        )
        / GAP0
    )
    assert abs(res["misfit"][0] / ref - 1) < 0.05


def test_fig2a_pair_misfit_is_smallest_near_the_papers_small_order():
    """k = 5000 N/m, c = 0.4 kg/s: the misfit minimum lies near the paper's 0.065, far below
    the misfit at alpha = 0 (spring) and at the paper's Fig. 2(b) order 0.7."""
    alphas = [0.0, 0.03, 0.065, 0.1, 0.2, 0.7]
    res = fig2b_misfit([(K, C)], alphas, t_end=T_END, steps=100, max_steps=1000)[(K, C)]
    mis = dict(zip(alphas, res["misfit"], strict=False))
    assert 0.03 <= res["alpha_min"] <= 0.1
    assert res["misfit_min"] < 0.3 * mis[0.0]
    assert res["misfit_min"] < 0.1 * mis[0.7]
