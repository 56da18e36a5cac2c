"""Pendulum swing-up: a small, fast continuous-control env for learner tests and quick checks.

The classic task with Gym's ``Pendulum-v1`` equations (g 10, m 1, l 1, dt 0.05 s, torque within
+/-2, speed within +/-8 rad/s, 200-step episodes ending by truncation, reward
-(theta^2 + 0.1 theta_dot^2 + 0.001 u^2) with theta 0 upright), written in JAX in the same
``MjxEnv`` shape as the leg env so the same wrappers and trainer run it. A random policy scores
about -1200 per episode, a good swing-up policy about -150. ``mj_model`` is a matching MJCF
pendulum, for rendering only (the dynamics are the closed-form ones above).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import mujoco
from flax import struct
from mujoco import mjx

from envs.config_utils import replace_fields
from envs.mjx_env import MjxEnv, State
from envs.pendulum_config import PendulumConfig, default_config

_MJCF = """
<mujoco model="pendulum">
  <option timestep="0.05"/>
  <worldbody>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 1" size="0.04" mass="1"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" ctrlrange="-2 2"/></actuator>
</mujoco>
"""


@struct.dataclass
class PendulumData:
    qpos: jax.Array  # [1] angle, 0 upright
    qvel: jax.Array  # [1]


class PendulumEnv(MjxEnv):
    """Swing-up with actions in [-max_torque, max_torque]."""

    def __init__(self, config: PendulumConfig | None = None, config_overrides: dict[str, Any] | None = None):
        self.config = replace_fields(config or default_config(), config_overrides)
        self.action_low = -self.config.max_torque
        self.action_high = self.config.max_torque
        self._mj_model = None

    def reset(self, rng: jax.Array) -> State:
        rng, k1, k2 = jax.random.split(rng, 3)
        data = PendulumData(
            jax.random.uniform(k1, (1,), minval=-jnp.pi, maxval=jnp.pi),
            jax.random.uniform(k2, (1,), minval=-1.0, maxval=1.0),
        )
        zero = jnp.zeros(())
        info = {"rng": rng, "step": jnp.zeros((), jnp.int32), "truncation": zero}
        return State(data, self._obs(data), zero, zero, {"reward/cost": zero}, info)

    def step(self, state: State, action: jax.Array) -> State:
        c = self.config
        th, thdot = state.data.qpos[0], state.data.qvel[0]
        u = jnp.clip(action[0], -c.max_torque, c.max_torque)
        angle = jnp.mod(th + jnp.pi, 2 * jnp.pi) - jnp.pi
        cost = angle**2 + 0.1 * thdot**2 + 0.001 * u**2
        accel = 3 * c.gravity / (2 * c.length) * jnp.sin(th) + 3.0 / (c.mass * c.length**2) * u
        new_thdot = jnp.clip(thdot + accel * c.ctrl_dt, -c.max_speed, c.max_speed)
        data = PendulumData(jnp.reshape(th + new_thdot * c.ctrl_dt, (1,)), jnp.reshape(new_thdot, (1,)))
        step = state.info["step"] + 1
        truncation = (step >= c.episode_steps).astype(jnp.float32)
        info = {**state.info, "step": step, "truncation": truncation}
        return state.replace(
            data=data, obs=self._obs(data), reward=-cost, done=truncation, metrics={"reward/cost": -cost}, info=info
        )

    @staticmethod
    def _obs(data: PendulumData) -> jax.Array:
        th, thdot = data.qpos[0], data.qvel[0]
        return jnp.stack([jnp.cos(th), jnp.sin(th), thdot])

    @property
    def observation_size(self) -> int:
        return 3

    @property
    def action_size(self) -> int:
        return 1

    @property
    def mj_model(self) -> mujoco.MjModel:
        if self._mj_model is None:
            self._mj_model = mujoco.MjModel.from_xml_string(_MJCF)
        return self._mj_model

    @property
    def mjx_model(self) -> mjx.Model:
        return mjx.put_model(self.mj_model)
