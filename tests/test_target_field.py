"""The JAX target velocity field against a plain NumPy reading of L2M2019's formulas."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from envs import target_field as tf


def numpy_field_grid(sink, center, sink_distance, phase):
    """L2M2019's global map: the field sampled on the 81 x 81, 0.5 m grid around ``center``."""
    axis = np.arange(-20.0, 20.0 + 1e-9, 0.5)
    gx, gy = np.meshgrid(center[0] + axis, center[1] + axis, indexing="ij")
    dx, dy = sink[0] - gx, sink[1] - gy
    d = np.hypot(dx, dy)
    speed = np.where(
        d > sink_distance + 1,
        1.8,
        np.where(
            d > 1, 1.3 + 0.5 * np.sin(phase + 2 * np.pi * d / sink_distance),
            d * (1.3 + 0.5 * np.sin(phase + 2 * np.pi / sink_distance)),
        ),
    )  # fmt: skip
    return center[0] + axis, center[1] + axis, np.stack([dx / d * speed, dy / d * speed], axis=-1)


def numpy_global(field, q):
    xs, ys, grid = numpy_field_grid(np.asarray(field.sink), np.asarray(field.map_center),
                                    float(field.sink_distance), float(field.phase))  # fmt: skip
    q = np.stack([np.clip(q[..., 0], xs[0], xs[-1]), np.clip(q[..., 1], ys[0], ys[-1])], axis=-1)
    return np.stack([RegularGridInterpolator((xs, ys), grid[..., c])(q) for c in (0, 1)], axis=-1)


def numpy_local(field, xy, yaw):
    offsets = np.arange(-5.0, 6.0)
    gx, gy = np.meshgrid(offsets, offsets, indexing="ij")
    q = np.stack([np.cos(yaw) * gx - np.sin(yaw) * gy, np.sin(yaw) * gx + np.cos(yaw) * gy], axis=-1) + xy
    v = numpy_global(field, q)
    return np.stack(
        [np.cos(yaw) * v[..., 0] + np.sin(yaw) * v[..., 1], -np.sin(yaw) * v[..., 0] + np.cos(yaw) * v[..., 1]]
    )


@pytest.mark.parametrize("difficulty", [1, 2, 3])
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_local_map_matches_numpy(difficulty, seed):
    field = tf.init_field(jax.random.PRNGKey(seed), difficulty)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        xy = rng.uniform(-8, 8, 2).astype(np.float32)
        yaw = np.float32(rng.uniform(-np.pi, np.pi))
        ours = np.asarray(tf.local_map(field, jnp.asarray(xy), jnp.asarray(yaw), difficulty))
        np.testing.assert_allclose(ours, numpy_local(field, xy, yaw), atol=2e-5)
    # far outside the grid: edge values (nearest) extrapolation
    far = np.array([60.0, -45.0], np.float32)
    np.testing.assert_allclose(np.asarray(tf.global_velocity(field, jnp.asarray(far), difficulty)),
                               numpy_global(field, far[None])[0], atol=2e-5)  # fmt: skip


def test_sink_placement_by_difficulty():
    keys = jax.random.split(jax.random.PRNGKey(3), 200)
    for difficulty, max_angle in ((1, 1e-6), (2, np.pi / 2), (3, np.pi)):
        fields = jax.vmap(lambda k, d=difficulty: tf.init_field(k, d))(keys)
        dist = np.linalg.norm(np.asarray(fields.sink), axis=1)
        angle = np.arctan2(fields.sink[:, 1], fields.sink[:, 0])
        assert np.all((dist >= 5.0) & (dist <= 7.0))
        assert np.all(np.abs(angle) <= max_angle + 1e-5)
        assert np.all((fields.reach_time >= 2.0) & (fields.reach_time <= 4.0))
        if difficulty > 1:
            assert np.abs(angle).max() > 0.8 * max_angle  # really spread over the range
    # different seeds, different fields; same seed, same field
    assert len({tuple(np.round(s, 5)) for s in np.asarray(fields.sink)}) == len(keys)


def test_speed_profile_and_slow_down_at_the_sink():
    field = tf.init_field(jax.random.PRNGKey(0), 2)
    sink = np.asarray(field.sink)
    near = sink + np.array([0.5, 0.0])  # inside 1 m: linear slow-down toward 0
    v = np.asarray(tf.node_velocity(field, jnp.asarray(near)))
    expected = 0.5 * (1.3 + 0.5 * np.sin(float(field.phase) + 2 * np.pi / float(field.sink_distance)))
    assert np.linalg.norm(v) == pytest.approx(abs(expected), rel=1e-5)
    assert np.dot(v, sink - near) * expected > 0  # points at the sink
    speeds = [
        np.linalg.norm(tf.node_velocity(field, jnp.asarray(p)))
        for p in np.random.default_rng(0).uniform(-4, 4, (50, 2))
    ]
    assert 0.0 <= min(speeds) and max(speeds) <= 1.8 + 1e-6


def test_reaching_targets():
    dt = 0.01
    for difficulty, n_targets in ((2, None), (3, 2)):
        field = tf.init_field(jax.random.PRNGKey(5), difficulty)
        key = jax.random.PRNGKey(9)
        bonuses = 0
        for _ in range(4):
            first = np.asarray(field.sink)
            steps = 0
            while True:
                key, sub = jax.random.split(key)
                field = tf.update_field(field, sub, field.sink + 0.1, dt, difficulty)
                steps += 1
                if bool(field.reached) or steps > 500:
                    break
            if steps > 500:
                break
            bonuses += 1
            assert steps * dt > 2.0  # stayed U(2, 4) s within 0.3 m
            moved = np.linalg.norm(np.asarray(field.sink) - first)
            if n_targets is None or bonuses < n_targets:
                assert 5.0 <= moved <= 7.0 and float(field.time_at_sink) == 0.0
        if n_targets is not None:
            assert bonuses == n_targets  # difficulty 3: two targets, then no more
        else:
            assert bonuses == 4


def test_constant_field_at_difficulty_0():
    field = tf.init_field(jax.random.PRNGKey(0), 0)
    m = np.asarray(tf.local_map(field, jnp.zeros(2), jnp.asarray(np.pi / 2), 0))
    np.testing.assert_allclose(m[0], 0.0, atol=1e-6)  # facing left: 1.4 m/s forward is to the right
    np.testing.assert_allclose(m[1], -1.4, atol=1e-6)
