"""Seal friction of both actuators against its definition: at a constant stroke
velocity v the friction force settles at F_c sgn(v) + b v (Coulomb plus viscous);
with the option off the hydraulic strut keeps its two states and numbers."""

from __future__ import annotations

import pytest

import actuators


def _settled_friction(model, v: float, index: int, t_end: float = 0.5, h: float = 1e-5) -> float:
    """Integrate the friction state alone at stroke velocity v [m/s] (explicit Euler)."""
    x = model.initial_state(0.0)
    stroke = 0.0
    for _ in range(int(t_end / h)):
        d = model.derivative(x, 0.0, stroke, v)
        x[index] += h * d[index]
        stroke += h * v
    return x[index]


@pytest.mark.parametrize("v", [-0.2, -0.05, 0.01, 0.1, 0.3])
def test_hydraulic_seal_friction_against_velocity(v):
    m = actuators.load("hydraulic", friction_coulomb=100.0, friction_viscous=200.0, friction_stiffness=1e6)
    assert m.n_states == 3
    f = _settled_friction(m, v, 2)
    assert f == pytest.approx(100.0 * (1 if v > 0 else -1) + 200.0 * v, rel=1e-3)
    # the force the strut exerts is the pressure force less the friction; transducers see A P_L only
    states = [1e6, 0.0, f]
    assert m.force(states) == pytest.approx(m.params.piston_area * 1e6 - f)
    assert m.pressure_force(states)[0] == pytest.approx(m.params.piston_area * 1e6)


@pytest.mark.parametrize("v", [-0.1, 0.02, 0.2])
def test_pneumatic_seal_friction_against_velocity(v):
    m = actuators.load("pneumatic")
    p = m.params
    f = _settled_friction(m, v, 3, t_end=0.4)
    assert f == pytest.approx(p.friction_coulomb * (1 if v > 0 else -1) + p.friction_viscous * v, rel=1e-3)


def test_hydraulic_without_friction_is_the_two_state_model():
    m = actuators.load("hydraulic")
    assert m.n_states == 2 and m.initial_state() == [0.0, 0.0]
    with pytest.raises(ValueError, match="friction_coulomb"):
        actuators.load("hydraulic", friction_stiffness=1e5)
