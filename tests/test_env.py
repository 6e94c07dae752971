"""make_env (dm_control) and the Gymnasium wrapper afc_mujoco/QuarterCar-v0."""

import math

import numpy as np
import pytest

from afc_mujoco import make_env
from afc_mujoco.env import RewardWeights
from afc_mujoco.rig.contract import OBSERVATION_KEYS
from afc_mujoco.simulation import simulate_run


def _drive(env, policy):
    """Run one episode with ``policy(obs) -> force``; body displacement and commands."""
    ts = env.reset()
    z, f = [], []
    while not ts.last():
        u = policy(ts.observation)
        f.append(u)
        ts = env.step([u])
        z.append(env.ground_truth()["z_s"])
    return ts, np.array(z), np.array(f)


@pytest.mark.parametrize("run", ["lqr", "hinf"])
def test_env_with_the_runs_controller_is_the_scenario_run(make_scenario, run):
    sc = make_scenario(road={"kind": "bump", "height": 0.02}, duration=1.0, actuator={"kind": "ideal"},
                       controllers=[{"kind": "passive"}, {"kind": "lqr"}, {"kind": "hinf"}])
    env = make_env(sc, run)
    env.controller.reset()
    ts, z, f = _drive(env, env.controller)
    env.close()
    r = simulate_run(sc, sc.run_names().index(run))
    assert ts.discount == 1.0 and env.ended_by == "time"
    assert len(z) == sc.n_control_steps
    np.testing.assert_array_equal(z, r.timeseries["z_s"][1:])
    np.testing.assert_array_equal(f, r.timeseries["f_cmd"][:-1])


def test_env_through_the_force_loop_is_the_scenario_run(make_scenario):
    sc = make_scenario(road={"kind": "sine", "amplitude": 0.01}, duration=0.5, actuator={"kind": "hydraulic"},
                       sim={"timestep": 0.0005, "control_timestep": 0.001},
                       controllers=[{"kind": "skyhook"}])
    env = make_env(sc)
    assert env.force_loop is not None
    env.controller.reset()
    _, z, _ = _drive(env, env.controller)
    np.testing.assert_array_equal(z, simulate_run(sc, 0).timeseries["z_s"][1:])


def test_specs_are_bounded_and_documented(make_scenario):
    sc = make_scenario(actuator={"kind": "ideal"}, controllers=[{"kind": "passive"}, {"kind": "skyhook"}])
    env = make_env(sc)                              # the first run with a strut
    assert env.run_name == "skyhook"
    spec = env.action_spec()
    load = env.physics.rig.static_tyre_load
    assert spec.shape == (1,) and spec.maximum == pytest.approx(3.0 * load) and spec.minimum == -spec.maximum
    assert "[N]" in spec.name
    obs_spec = env.observation_spec()
    assert tuple(obs_spec) == OBSERVATION_KEYS
    assert obs_spec["body_acc"].name == "body_acc [m/s^2]"
    assert set(env.reset().observation) == set(OBSERVATION_KEYS)
    assert make_env(sc, "skyhook", force_bound=500.0).action_spec().maximum == 500.0
    assert make_env(sc, 0).action_spec().maximum == 0.0          # passive: no strut
    with pytest.raises(ValueError, match="no run"):
        make_env(sc, "nope")


def test_reward_weights_and_bump_stop_termination(make_scenario):
    sc = make_scenario(road={"kind": "step", "height": 0.06}, duration=2.0, rig={"travel_limit": 0.01},
                       actuator={"kind": "ideal"}, controllers=[{"kind": "skyhook"}])
    env = make_env(sc, reward=RewardWeights(comfort=0.0, travel=1.0, road_holding=0.0),
                   terminate_on_bump_stop=True)
    ts = env.reset()
    rewards = []
    while not ts.last():
        ts = env.step([0.0])
        rewards.append(ts.reward)
    assert env.ended_by == "bump_stop" and ts.discount == 0.0
    assert len(rewards) < sc.n_control_steps
    assert rewards[-1] <= -1.0 + 1e-9      # |defl| >= travel limit: (d/d_ref)^2 >= 1
    with pytest.raises(ValueError):
        RewardWeights(comfort=-1.0)


def test_divergence_ends_the_episode(make_scenario):
    sc = make_scenario(actuator={"kind": "ideal"}, controllers=[{"kind": "skyhook"}])
    env = make_env(sc)
    first = env.reset().observation
    ts = env.step([math.nan])
    assert ts.last() and ts.discount == 0.0 and env.ended_by == "diverged"
    assert ts.observation == first
    assert env.step([0.0]).first()                 # the next step starts a new episode


def test_environments_share_a_process(make_scenario):
    """Callbacks are installed per step: interleaved environments and runs do not interfere."""
    sc = make_scenario(road={"kind": "bump", "height": 0.02, "start": 0.05}, duration=0.5,
                       actuator={"kind": "ideal"}, controllers=[{"kind": "skyhook"}])
    a, b = make_env(sc), make_env(sc)
    ta, tb = a.reset(), b.reset()
    za, zb = [], []
    while not ta.last():
        ta, tb = a.step([0.0]), b.step([0.0])
        za.append(a.ground_truth()["z_s"])
        zb.append(b.ground_truth()["z_s"])
        if len(za) == 10:
            simulate_run(sc, 0)            # a compile and a run in between
    np.testing.assert_array_equal(za, zb)
    assert max(np.abs(za)) > 1e-3


def test_gym_env_passes_the_checker_and_rolls_out():
    gym = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    import afc_mujoco.gym_env  # noqa: F401  (registers the id)

    env = gym.make("afc_mujoco/QuarterCar-v0", scenario="lqr_hinf_iso8608", overrides=["duration=0.5"])
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert obs.shape == (len(OBSERVATION_KEYS) - 1,) and info["run"] == "lqr" and info["t"] == 0.0  # t in info
    n, total = 0, 0.0
    while True:
        obs, r, terminated, truncated, info = env.step(env.action_space.sample())
        n, total = n + 1, total + r
        if terminated or truncated:
            break
    env.close()
    assert truncated and not terminated and n == 500
    assert math.isfinite(total) and total < 0
