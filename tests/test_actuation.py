"""Dynamic actuators wired into MuJoCo: the coupled rig against scipy."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import actuators
from afc_mujoco.simulation import simulate_run

# A valve command that switches at control instants (so a piecewise reference is exact).
SWITCH = 0.25  # [s]


def _command(model, t):
    u_max = max(abs(model.command_range[0]), abs(model.command_range[1]))
    k = int(math.floor(t / SWITCH + 1e-9))
    return (0.1 if k % 2 == 0 else -0.07) * u_max


def _reference(p, model, road, t_end, g):
    """eq. (1) with f_a from the model's states, tyre unilateral, DOP853 per
    command segment (the command is constant within each)."""
    m_s, m_u, k_s, b_s, k_t = (p[k] for k in ("sprung_mass", "unsprung_mass", "k_s", "b_s", "k_t"))
    W = (m_s + m_u) * g
    n = model.n_states

    def rhs(t, y, u):
        zs, zu, vs, vu = y[:4]
        x = y[4:]
        r = float(road(np.array([t]))[0][0])
        fa = model.force(list(x))
        fs = k_s * (zs - zu) + b_s * (vs - vu)
        tyre = max(0.0, W - k_t * (zu - r))
        dx = model.derivative(list(x), u, zs - zu, vs - vu)
        return [vs, vu, (-fs + fa) / m_s, (fs - fa - W + tyre) / m_u, *dx]

    y = np.concatenate([np.zeros(4), model.initial_state(0.0)])
    ts, ys = [], []
    t0 = 0.0
    while t0 < t_end - 1e-12:
        t1 = min(t_end, t0 + SWITCH)
        u = _command(model, t0 + 1e-9)
        grid = np.arange(round(t0 * 1000), round(t1 * 1000) + 1) / 1000.0
        sol = solve_ivp(rhs, (t0, t1), y, method="LSODA", rtol=1e-10, atol=1e-12, t_eval=grid, args=(u,),
                        max_step=1e-3)
        ts.append(sol.t[:-1])
        ys.append(sol.y[:, :-1].T)
        y = sol.y[:, -1]
        t0 = t1
    ts.append([t_end])
    ys.append(y[None, :])
    return np.concatenate(ts), np.concatenate(ys)


@pytest.mark.parametrize("kind", ["hydraulic", "pneumatic"])
def test_actuator_states_integrate_with_the_mechanics(make_scenario, kind):
    """A switching valve command on the rig with the body free: strut force RMS
    error <= 1 % of its RMS and body displacement within 1e-5 m of the coupled
    scipy solution (same ODEs, independent integration and wiring)."""
    sc = make_scenario(road={"kind": "sine", "amplitude": 0.01, "frequency": 1.5}, duration=1.0,
                       actuator={"kind": kind}, sim={"timestep": 0.0005, "control_timestep": 0.001},
                       controllers=[{"kind": "force_reference", "amplitude": 0.0}])
    model = actuators.load(kind)
    # Replace the force loop by the open-loop valve command under test.
    class OpenLoop:
        def reset(self):
            pass

        def __call__(self, f_cmd, obs):
            return _command(model, obs["t"] + 1e-9)

    run = simulate_run(sc, force_loop=lambda m: OpenLoop())
    ts = run.timeseries
    from afc_mujoco.scenario import make_scenario_road
    t_ref, y_ref = _reference(run.rig, model, make_scenario_road(sc), sc.duration, run.rig["gravity"])
    assert np.allclose(t_ref, ts["t"])
    f_ref = np.array([model.force(list(y[4:])) for y in y_ref])
    rms = float(np.sqrt(np.mean(f_ref ** 2)))
    assert rms > 50.0  # the strut really works
    assert np.sqrt(np.mean((ts["f_act"] - f_ref) ** 2)) <= 0.01 * rms
    assert np.max(np.abs(ts["z_s"] - y_ref[:, 0])) <= 1e-5


# ---- kinds from the registry; options that do not apply are refused ----------

SIM = {"timestep": 0.0005, "control_timestep": 0.001}  # stable for every dynamic model


def _refusal(make_scenario, **top):
    from afc_mujoco.scenario import ScenarioError
    with pytest.raises(ScenarioError) as exc:
        make_scenario(controllers=[{"kind": "pid_afc"}], **top)
    assert len(exc.value.messages) == 1
    return exc.value.messages[0]


def test_actuator_kinds_come_from_the_registry():
    from afc_mujoco import actuation
    from afc_mujoco.scenario import ActuatorConfig
    assert set(ActuatorConfig.KINDS) == set(actuators.MODELS) | {"ideal"}
    assert set(actuation.ADAPTERS) == set(actuators.MODELS) | {"none", "ideal"}
    for kind in ActuatorConfig.DYNAMIC:
        adapter = actuation.make_adapter(kind, param_set=None, params={})
        assert isinstance(adapter, actuation.ModelStrut) and adapter.model.name == kind
    assert isinstance(actuation.make_adapter("ideal", tau=0.01), actuation.IdealForce)
    with pytest.raises(ValueError, match="unknown actuator kind"):
        actuation.make_adapter("magnetic")


def test_force_loop_with_the_ideal_actuator_is_refused(make_scenario):
    msg = _refusal(make_scenario, actuator={"kind": "ideal"}, force_loop={"kp": 2.0})
    assert "force_loop" in msg and "ideal" in msg and "\n" not in msg
    # even at its default values: the table does nothing for the ideal strut
    assert "force_loop" in _refusal(make_scenario, force_loop={})


@pytest.mark.parametrize("actuator,key", [
    ({"kind": "hydraulic", "tau": 0.01}, "tau"),
    ({"kind": "pneumatic", "tau": 0.0}, "tau"),
    ({"kind": "ideal", "param_set": "default"}, "param_set"),
    ({"kind": "ideal", "params": {}}, "params"),
    ({"params": {"supply_pressure": 1e6}}, "params"),
])
def test_actuator_keys_of_another_kind_are_refused(make_scenario, actuator, key):
    msg = _refusal(make_scenario, actuator=actuator, sim=SIM)
    assert "actuator" in msg and key in msg


def test_actuator_keys_of_the_kind_act(make_scenario):
    from afc_mujoco import actuation
    sc = make_scenario(actuator={"kind": "hydraulic", "param_set": "seed_printed",
                                 "params": {"supply_pressure": 8e6}}, sim=SIM, force_loop={"kp": 0.5})
    adapter = actuation.make_adapter(sc.actuator.kind, **sc.actuator.adapter_args())
    assert adapter.model.params.supply_pressure == 8e6
    assert adapter.model.params.alpha == actuators.load("hydraulic", "seed_printed").params.alpha
    assert sc.force_loop.kp == 0.5
    ideal = make_scenario(actuator={"kind": "ideal", "tau": 0.01})
    assert actuation.make_adapter(ideal.actuator.kind, **ideal.actuator.adapter_args()).tau == 0.01


def test_flow_compensation_needs_a_model_with_it(make_scenario):
    msg = _refusal(make_scenario, actuator={"kind": "pneumatic"}, force_loop={"compensation": "flow"}, sim=SIM)
    assert "force_loop.compensation" in msg and "pneumatic" in msg


def test_supply_factor_scales_the_models_supply_parameter():
    from afc_mujoco import actuation
    for kind in ("hydraulic", "pneumatic"):
        strut = actuation.make_adapter(kind, param_set=None, params={})
        key = strut.nominal.supply_pressure_param
        nominal = getattr(strut.nominal.params, key)
        strut.set_supply_factor(0.5)
        assert getattr(strut.model.params, key) == nominal * 0.5
        strut.set_supply_factor(1.0)
        assert strut.model is strut.nominal
