"""Wall analysis: docs/paper.md §7.3 vectors and §6.2 trajectories."""

from __future__ import annotations

import math

import pytest

from cpsnav.analysis import centroid_eq13, centroid_eq16, centroid_true_continuous, simulate_wall

R = math.radians


@pytest.mark.parametrize("th,xr,want", [(2, 5, 0.6509), (10, 5, 3.1839), (10, 1.5, 0.9845), (45, 1.5, 5.8278)])
def test_eq16_best_reading(th, xr, want):
    assert centroid_eq16(R(th), xr) == pytest.approx(want, abs=1e-3)


def test_eq16_domain_limit_and_variants():
    assert centroid_eq16(R(70), 2.0) == pytest.approx(74.9, abs=0.05)
    assert centroid_eq16(R(2), 5, variant="cos2") == pytest.approx(1.302, abs=2e-3)
    assert centroid_eq16(R(2), 5, variant="exp") == pytest.approx(0.241, abs=2e-3)


@pytest.mark.parametrize("th,xr,want", [(0, 5, -6.1096), (2, 5, -6.0877), (10, 1.5, -1.8837)])
def test_eq13_disparity(th, xr, want):
    assert centroid_eq13(R(th), xr) == pytest.approx(want, abs=1e-3)


@pytest.mark.parametrize("th,want", [(2, 1.854), (10, 9.386), (30, 31.520), (45, 58.180)])
def test_true_continuous(th, want):
    assert centroid_true_continuous(R(th), 5.0) == pytest.approx(want, abs=2e-3)


def test_wall_eq16_normalised_reproduces_fig11():
    r = simulate_wall("eq16", normalised=True, kappa1=0.0876)
    assert r["reached_90"] and not r["collided"]
    assert r["x_rel_end_m"] == pytest.approx(1.502, abs=0.02)
    assert r["y_rel_end_m"] == pytest.approx(-3.976, abs=0.02)
    assert r["t_s"] == pytest.approx(19.56, abs=0.05)


def test_wall_eq16_pixel_collides():
    r = simulate_wall("eq16", normalised=False, kappa1=0.1)
    assert r["collided"]
    assert r["t_s"] == pytest.approx(16.98, abs=0.1)
    assert r["theta_end_deg"] == pytest.approx(24.3, abs=0.5)


def test_wall_head_on_collides():
    r = simulate_wall("eq16", theta0_deg=0.0)
    assert r["collided"] and r["theta_end_deg"] == 0.0


def test_wall_raycast_paper_creeps_in_robust_turns_away():
    p = simulate_wall("raycast", kappa1=0.1, r_max=4.5)
    assert p["collided"] and p["t_s"] == pytest.approx(26, abs=1) and 80 < p["theta_end_deg"] < 88
    rb = simulate_wall("raycast", kappa1=0.1, r_max=4.5, mode="robust")
    assert not rb["collided"] and rb["theta_end_deg"] > 100
    assert rb["min_x_rel_m"] == pytest.approx(0.51, abs=0.05)


def test_wall_eq13_turns_the_wrong_way():
    r = simulate_wall("eq13", kappa1=0.1)
    assert r["singular"] and r["theta_end_deg"] < -50
    assert r["x_rel_end_m"] == pytest.approx(2.27, abs=0.02)
