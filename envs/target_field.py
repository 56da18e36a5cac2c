"""L2M2019's target velocity field ("sinks"), pure JAX and vmappable.

Follows osim-rl's ``envs/target/v_tgt_field.py`` (VTgtField / VTgtSink): a sink placed
r ~ U(5, 7) m away at an angle drawn per difficulty; around it a field of target velocities
pointing at the sink with speed 1.3 + 0.5 sin(phi0 + 2 pi d / d_sink) (1.8 beyond d_sink + 1,
slowing linearly to 0 inside 1 m); the sink is reached after staying within 0.3 m for U(2, 4) s,
then the next one appears. L2M2019 samples the field on an 81 x 81 grid (0.5 m, +/-20 m around the
agent at the time the sink was made) and reads it by bilinear interpolation with edge clamping;
here the grid node values are computed on the fly, which gives the same numbers without storing
the grid. Coordinates are L2M2019's 2-D plane: (x forward, y = -z leftward), in metres.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs.l2m2019_config import DIFFICULTY_LEVELS

GRID_HALF_WIDTH = 20.0
GRID_SPACING = 0.5
LOCAL_OFFSETS = np.arange(-5.0, 6.0)  # the 11 x 11 observed map, 1 m spacing
# difficulty -> (sink angle half range in rad, number of new targets); difficulty 0 is constant.
DIFFICULTY = {0: (0.0, 0), 1: (0.0, np.inf), 2: (np.pi / 2, np.inf), 3: (np.pi, 2)}
assert tuple(DIFFICULTY) == DIFFICULTY_LEVELS


class FieldParams(NamedTuple):
    """L2M2019's target-field constants (the env's config sets them)."""

    sink_distance_min: float = 5.0  # m
    sink_distance_max: float = 7.0
    speed_min: float = 0.8  # m/s; the profile is mean + amp sin(...) over [min, max]
    speed_max: float = 1.8
    slow_down_radius: float = 1.0  # m: linear slow-down to 0 inside it
    reach_radius: float = 0.3  # m
    reach_time_min: float = 2.0  # s
    reach_time_max: float = 4.0
    constant_speed: float = 1.4  # m/s forward, difficulty 0


L2M2019_FIELD = FieldParams()


def field_params(config) -> FieldParams:
    """The field parameters of an ``L2M2019Config`` (its sink, speed and reach fields)."""
    c = config
    return FieldParams(c.sink_distance_min, c.sink_distance_max, c.target_speed_min, c.target_speed_max,
                       c.slow_down_radius, c.reach_radius, c.reach_time_min, c.reach_time_max,
                       c.constant_target_speed)  # fmt: skip


class FieldState(NamedTuple):
    sink: jax.Array  # [2]
    map_center: jax.Array  # [2] agent position when the sink was made
    sink_distance: jax.Array  # d_sink: distance agent-sink at creation
    phase: jax.Array  # phi0
    reach_time: jax.Array  # t0_target, s
    time_at_sink: jax.Array  # t_target, s
    path_angle: jax.Array  # path_th
    target_index: jax.Array  # i_target (starts at 1)
    reached: jax.Array  # bool: a target was reached at the last update


def _sink(key, origin, path_angle, agent, half_range, target_index, reached, p: FieldParams) -> FieldState:
    """A new sink r ~ U(5, 7) m from ``origin`` along path_angle + U(-half_range, half_range)."""
    k_r, k_th, k_phi, k_t = jax.random.split(key, 4)
    r = jax.random.uniform(k_r, (), minval=p.sink_distance_min, maxval=p.sink_distance_max)
    dth = jax.random.uniform(k_th, (), minval=-half_range, maxval=half_range) if half_range > 0 else jnp.zeros(())
    angle = path_angle + dth
    sink = origin + r * jnp.stack([jnp.cos(angle), jnp.sin(angle)])
    return FieldState(
        sink=sink,
        map_center=agent,
        sink_distance=jnp.linalg.norm(sink - agent),
        phase=jax.random.uniform(k_phi, (), minval=-jnp.pi, maxval=jnp.pi),
        reach_time=jax.random.uniform(k_t, (), minval=p.reach_time_min, maxval=p.reach_time_max),
        time_at_sink=jnp.zeros(()),
        path_angle=angle,
        target_index=target_index,
        reached=reached,
    )


def init_field(
    key: jax.Array, difficulty: int, agent_xy: jax.Array | None = None, params: FieldParams = L2M2019_FIELD
) -> FieldState:
    """The first sink, drawn around the agent (at the origin by default)."""
    agent = jnp.zeros(2) if agent_xy is None else jnp.asarray(agent_xy, dtype=jnp.float32)
    half_range, _ = DIFFICULTY[difficulty]
    one, no = jnp.ones((), jnp.int32), jnp.zeros((), bool)
    return _sink(key, agent, jnp.zeros(()), agent, half_range, one, no, params)


def node_velocity(field: FieldState, q: jax.Array, params: FieldParams = L2M2019_FIELD) -> jax.Array:
    """Target velocity at points q [..., 2] (what L2M2019 stores at its grid nodes)."""
    p = params
    delta = field.sink - q
    d = jnp.maximum(jnp.linalg.norm(delta, axis=-1), 1e-9)
    mean, amp = 0.5 * (p.speed_min + p.speed_max), 0.5 * (p.speed_max - p.speed_min)
    ds = field.sink_distance
    r = p.slow_down_radius
    speed = jnp.where(
        d > ds + r,
        p.speed_max,
        jnp.where(
            d > r,
            mean + amp * jnp.sin(field.phase + 2 * jnp.pi * d / ds),
            d / r * (mean + amp * jnp.sin(field.phase + 2 * jnp.pi * r / ds)),
        ),
    )
    return delta / d[..., None] * speed[..., None]


def global_velocity(field: FieldState, q: jax.Array, difficulty: int, params: FieldParams = L2M2019_FIELD) -> jax.Array:
    """Interpolated target velocity at query points q [..., 2] (bilinear, edges clamped)."""
    if difficulty == 0:
        return jnp.broadcast_to(jnp.asarray([params.constant_speed, 0.0], dtype=q.dtype), q.shape)
    n = round(2 * GRID_HALF_WIDTH / GRID_SPACING)
    u = (jnp.clip(q - field.map_center, -GRID_HALF_WIDTH, GRID_HALF_WIDTH) + GRID_HALF_WIDTH) / GRID_SPACING
    i0 = jnp.clip(jnp.floor(u), 0, n - 1)
    frac = u - i0
    corner = field.map_center - GRID_HALF_WIDTH + i0 * GRID_SPACING

    def at(di, dj):
        return node_velocity(field, corner + GRID_SPACING * jnp.asarray([di, dj], dtype=q.dtype), params)

    fx, fy = frac[..., :1], frac[..., 1:]
    return at(0, 0) * (1 - fx) * (1 - fy) + at(1, 0) * fx * (1 - fy) + at(0, 1) * (1 - fx) * fy + at(1, 1) * fx * fy


def local_map(
    field: FieldState, xy: jax.Array, yaw: jax.Array, difficulty: int, params: FieldParams = L2M2019_FIELD
) -> jax.Array:
    """The observed [2, 11, 11] map: velocities in the body frame on the body-frame grid.

    [c, i, j]: c = 0 forward, 1 leftward component; i indexes the forward offset i - 5 m, j the
    leftward offset j - 5 m.
    """
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    gx, gy = jnp.meshgrid(jnp.asarray(LOCAL_OFFSETS), jnp.asarray(LOCAL_OFFSETS), indexing="ij")
    q = jnp.stack([c * gx - s * gy, s * gx + c * gy], axis=-1) + xy
    v = global_velocity(field, q, difficulty, params)
    local = jnp.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]])
    return local.astype(xy.dtype)


def update_field(
    field: FieldState, key: jax.Array, xy: jax.Array, dt: float, difficulty: int, params: FieldParams = L2M2019_FIELD
) -> FieldState:
    """One control step: count time at the sink; once reached, flag it and place the next sink."""
    if difficulty == 0:
        return field._replace(reached=jnp.zeros((), bool))
    half_range, n_new = DIFFICULTY[difficulty]
    near = jnp.linalg.norm(field.sink - xy) < params.reach_radius
    t = jnp.where(near, field.time_at_sink + dt, 0.0)
    reached = (t > field.reach_time) & (field.target_index <= n_new)
    make_new = reached & (field.target_index < n_new)
    new = _sink(key, field.sink, field.path_angle, xy, half_range, field.target_index, field.reached, params)
    out = jax.tree.map(lambda a, b: jnp.where(make_new, a, b), new, field)
    return out._replace(
        time_at_sink=jnp.where(reached, 0.0, t),
        target_index=field.target_index + reached.astype(jnp.int32),
        reached=reached,
    )
