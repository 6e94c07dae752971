"""Gymnasium wrapper of :func:`afc_mujoco.make_env`: ``afc_mujoco/QuarterCar-v0``.

Needs the optional extra ``gym`` (``pip install 'afc-mujoco[gym]'``)::

    import gymnasium as gym
    import afc_mujoco.gym_env  # registers afc_mujoco/QuarterCar-v0
    env = gym.make("afc_mujoco/QuarterCar-v0", scenario="lqr_hinf_iso8608", run="lqr")

Spaces: the action is the normalised desired strut force in [-1, 1]
(float32, shape (1,)), scaled by the environment's force bound [N]
(:attr:`QuarterCarEnv.force_bound`); the observation is the float64 vector of
:data:`~afc_mujoco.rig.contract.OBSERVATION_KEYS` in that order (t [s],
body_acc, wheel_acc [m/s^2], susp_defl, body_disp, road_disp [m], f_act [N]).
The reward is that of :class:`~afc_mujoco.env.RewardWeights` (``comfort``,
``travel``, ``road_holding`` keywords).  ``terminated`` on a diverged step or a
bump-stop contact (then the reward is ``divergence_penalty`` for a divergence),
``truncated`` at the scenario's duration.  The rig is deterministic: the seed
of ``reset`` seeds :attr:`np_random` only, the road is the scenario's.

Strict: ``step`` before the first ``reset`` or after ``terminated``/``truncated`` raises
``gymnasium.error.ResetNeeded`` ("call reset() before step()"); an action that is not a
finite real array of shape (1,) -- another shape, a string, a bool, a complex, a NaN or an
infinity -- raises a ValueError naming the action space (a value outside [-1, 1] is clipped).
"""

from __future__ import annotations

import math

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # pragma: no cover - the message is the point
    raise ImportError("afc_mujoco.gym_env needs gymnasium: pip install 'afc-mujoco[gym]'") from None

from .env import RewardWeights, action_value, make_env
from .rig.contract import OBSERVATION_KEYS

__all__ = ["QuarterCarEnv", "ENV_ID"]

ENV_ID = "afc_mujoco/QuarterCar-v0"

#: ``RigEnvironment.ended_by`` -> how the episode ended (the ResetNeeded message).
_ENDED = {"time": "the episode was truncated at the scenario's duration",
          "bump_stop": "the episode terminated on a bump-stop contact",
          "diverged": "the episode terminated: the simulation diverged"}


class QuarterCarEnv(gymnasium.Env):
    """One run of a scenario as a Gymnasium environment (see the module text).

    scenario: a Scenario, a scenario file or a shipped name; run: index or
    name (None: the first run with a strut); overrides: ``key=value``
    settings; comfort, travel, road_holding: reward weights [-];
    force_bound: force at action 1 [N] (default: see :mod:`afc_mujoco.env`);
    divergence_penalty: reward of a diverged step [-].
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="lqr_hinf_iso8608", run=None, overrides=None, *, comfort: float = 1.0,
                 travel: float = 0.1, road_holding: float = 0.1, force_bound: float | None = None,
                 divergence_penalty: float = -1e3, render_mode=None):
        if render_mode is not None:
            raise ValueError(f"QuarterCarEnv renders nothing (render_mode {render_mode!r}); "
                             "write a recording from a scenario run instead")
        self.render_mode = None
        self._env = make_env(scenario, run, overrides=overrides, action="force", force_bound=force_bound,
                             reward=RewardWeights(comfort, travel, road_holding), terminate_on_bump_stop=True)
        spec = self._env.action_spec()
        #: Force [N] of action 1 (0 for a passive run: the action is ignored).
        self.force_bound = float(np.max(spec.maximum))
        self._penalty = float(divergence_penalty)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        low = np.full(len(OBSERVATION_KEYS), -np.inf)
        low[0] = 0.0
        self.observation_space = spaces.Box(low, np.inf, dtype=np.float64)
        self._last = np.zeros(len(OBSERVATION_KEYS))
        #: Why step() needs a reset() first (None during an episode); the dm_control environment
        #: would silently start a new episode instead (dm_env's convention), with no reward.
        self._ended: str | None = "no episode has started"

    @property
    def rig_env(self):
        """The underlying :class:`~afc_mujoco.env.RigEnvironment`."""
        return self._env

    def _vector(self, obs) -> np.ndarray:
        return np.array([obs[k] for k in OBSERVATION_KEYS], dtype=np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        ts = self._env.reset()
        self._ended = None
        self._last = self._vector(ts.observation)
        return self._last.copy(), {"run": self._env.run_name}

    def step(self, action):
        if self._ended is not None:
            raise gymnasium.error.ResetNeeded(f"QuarterCarEnv.step: {self._ended}; call reset() before step()")
        a = action_value(action, "QuarterCarEnv.step", shapes=((1,),), finite=True, expected=self._expected_action)
        a = min(1.0, max(-1.0, a))
        ts = self._env.step([a * self.force_bound])
        ended = self._env.ended_by
        info = {"ended_by": ended} if ended else {}
        if ended:
            self._ended = _ENDED[ended]
        if ended == "diverged":  # the state is unusable: keep the last good observation
            return self._last.copy(), self._penalty, True, False, info
        obs = self._vector(ts.observation)
        self._last = obs
        reward = float(ts.reward) if math.isfinite(ts.reward) else self._penalty
        return obs.copy(), reward, ended == "bump_stop", ended == "time", info

    def _expected_action(self) -> str:   # built only for the error message
        return f"a finite real array of shape (1,) in the action space {self.action_space}"

    def close(self):
        self._env.close()


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="afc_mujoco.gym_env:QuarterCarEnv")
