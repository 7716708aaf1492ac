"""labkit.imitation.dynamical_system: RK4 rollouts of a field, their convergence, and a field
made to vanish at its target."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.imitation import (
    RadialBasisField,
    convergence,
    integrate,
    random_starts,
    vanishing_at,
)


def _linear(x):
    return -np.asarray(x, dtype=float)


def test_integrate_is_fourth_order_on_a_linear_field():
    start = np.array([[1.0, -2.0]])
    errors = []
    for dt in (0.1, 0.05):
        steps = int(round(1.0 / dt))
        path = integrate(_linear, start, dt, steps)
        assert path.shape == (1, steps + 1, 2)
        errors.append(np.abs(path[0, -1] - start[0] * np.exp(-1.0)).max())
    # halving the step divides RK4's error by about 2⁴ = 16 (measured 16.7)
    assert 12 < errors[0] / errors[1] < 20


def test_convergence_reports_each_start():
    starts = random_starts([-5, -5], [5, 5], 20, np.random.default_rng(0))
    result = convergence(_linear, starts, np.zeros(2), dt=0.05, steps=200, radius=0.01)
    assert result.fraction == 1.0 and result.failure(0) == ""
    stuck = convergence(
        lambda x: np.zeros_like(x), starts, np.zeros(2), dt=0.1, steps=5, radius=0.01
    )
    assert stuck.fraction == 0.0 and "spurious equilibrium" in stuck.failure(0)


def test_vanishing_at_zeroes_the_target_and_keeps_the_rest():
    target = np.array([1.0, 2.0])

    def field(x):  # a constant drift of (3, −1) plus a spring: not zero at the target
        return np.array([3.0, -1.0]) - (np.asarray(x) - target)

    shifted = vanishing_at(field, target, width=0.5)
    assert np.allclose(shifted(target[None]), 0.0)
    far = target + np.array([[4.0, 0.0], [0.0, -5.0]])
    assert np.allclose(shifted(far), field(far), atol=1e-12)  # exp(−64) of the offset
    near = target + np.array([[0.5, 0.0]])  # one width away: e⁻¹ of the offset subtracted
    assert np.allclose(shifted(near), field(near) - np.exp(-1.0) * np.array([3.0, -1.0]))
    with pytest.raises(ValueError, match="width must be a positive distance"):
        vanishing_at(field, target, width=0.0)
    with pytest.raises(ValueError, match=r"target must be a finite vector"):
        vanishing_at(field, [[1.0, 2.0]], width=1.0)


def test_a_radial_basis_field_fits_its_data_and_fades_away_from_it():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (200, 2))
    v = np.column_stack([-x[:, 1], x[:, 0]])  # a rotation, smooth: RBFs fit it closely
    grid = np.stack(np.meshgrid(*(np.linspace(-1, 1, 8),) * 2), -1).reshape(-1, 2)
    field = RadialBasisField.fit(x, v, grid, width=0.3)
    assert np.abs(field(x) - v).max() < 0.06  # measured 0.032 (ridge 1e-3); v itself reaches 1.4
    assert np.abs(field(np.array([[10.0, 10.0]]))).max() < 1e-12  # zero far from every centre
    features = field.features(grid[:1])
    assert features.shape == (1, 64) and features[0, 0] == 1.0
    with pytest.raises(ValueError, match="share their dimension"):
        RadialBasisField.fit(x, v[:, :1], grid, width=0.3)
    with pytest.raises(ValueError, match="width must be > 0"):
        RadialBasisField.fit(x, v, grid, width=0.0)
