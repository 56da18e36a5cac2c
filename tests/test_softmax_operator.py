"""SD3's softmax operator against NumPy, with and without importance weights, at extreme beta."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from atsd3_jax import softmax_operator


def numpy_softmax(q, beta, p=None):
    q = np.asarray(q, np.float64)
    e = np.exp(beta * (q - q.max(-1, keepdims=True)))
    if p is not None:
        e = e / p
    return (q * e).sum(-1) / e.sum(-1)


@pytest.mark.parametrize("beta", [0.0, 0.05, 1.0, 10.0])
def test_matches_numpy(beta):
    q = np.random.default_rng(0).normal(size=(8, 50)) * 5
    np.testing.assert_allclose(
        np.asarray(softmax_operator(jnp.asarray(q), beta)), numpy_softmax(q, beta), rtol=2e-5, atol=1e-5
    )


def test_importance_weights_divide_by_the_density():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(4, 50))
    noise = rng.normal(scale=0.2, size=(4, 50, 22))
    log_p = (-0.5 * (noise / 0.2) ** 2 - np.log(0.2 * np.sqrt(2 * np.pi))).sum(-1)  # product of Gaussians
    out = softmax_operator(jnp.asarray(q), 0.5, jnp.asarray(log_p))
    shift = log_p - log_p.max(-1, keepdims=True)  # p up to a constant factor, which cancels
    np.testing.assert_allclose(np.asarray(out), numpy_softmax(q, 0.5, np.exp(shift)), rtol=1e-4, atol=1e-5)


def test_limits():
    q = jnp.asarray(np.random.default_rng(2).normal(size=(6, 50)))
    np.testing.assert_allclose(np.asarray(softmax_operator(q, 0.0)), np.asarray(q.mean(-1)), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(softmax_operator(q, jnp.inf)), np.asarray(q.max(-1)))
    np.testing.assert_allclose(np.asarray(softmax_operator(q, 1e4)), np.asarray(q.max(-1)), atol=1e-3)
    # bounded by mean and max, increasing in beta
    values = [np.asarray(softmax_operator(q, b)) for b in (0.0, 0.1, 1.0, 10.0)]
    assert all(np.all(a <= b + 1e-6) for a, b in itertools.pairwise(values))


def test_stable_for_large_values_and_differentiable():
    q = jnp.asarray([[1e4, 1e4 + 1.0, 0.0, -1e4]])
    assert np.isfinite(float(softmax_operator(q, 1.0)[0]))
    assert float(softmax_operator(q, 1.0)[0]) == pytest.approx(1e4 + 1 / (1 + np.exp(-1)), rel=1e-6)
    g = jax.grad(lambda x: softmax_operator(x, 0.05).sum())(jnp.ones((3, 50)))
    assert np.all(np.isfinite(np.asarray(g)))
    np.testing.assert_allclose(np.asarray(g.sum(-1)), 1.0, rtol=1e-5)  # a weighted mean
