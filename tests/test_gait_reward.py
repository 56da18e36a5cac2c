"""R_g terms on hand-computed cases, the normative data and the gait phase."""

import jax.numpy as jnp
import numpy as np
import pytest

from envs import gait_reward as gr


def test_normative_data_shipped():
    norm = gr.load_normative("free")
    assert norm.pct.tolist() == list(range(0, 101, 2))
    assert norm.mean.shape == norm.sd.shape == (4, 51)
    knee = norm.mean[gr.JOINTS.index("knee_flexion")]
    assert 50 < knee.max() < 70 and knee.argmax() * 2 in range(66, 80)  # swing-phase knee flexion peak
    assert np.all(norm.sd > 0)
    with pytest.raises(ValueError, match="unknown speed group 'brisk'"):
        gr.load_normative("brisk")


def test_f_is_maximal_at_the_desired_angle_and_g_zero_inside_the_band():
    mean, sd = jnp.array([[10.0]]), jnp.array([[4.0]])
    f, g = gr.gait_terms(mean, mean, sd)
    assert float(f[0, 0]) == pytest.approx(1 / (4.0 * np.sqrt(2 * np.pi)))
    assert float(g[0, 0]) == 0.0
    f_in, g_in = gr.gait_terms(jnp.array([[13.0]]), mean, sd)  # inside +/-1 SD
    assert float(g_in[0, 0]) == 0.0 and float(f_in[0, 0]) < float(f[0, 0])
    assert float(f_in[0, 0]) == pytest.approx(np.exp(-9 / 32) / (4 * np.sqrt(2 * np.pi)))
    _, g_hi = gr.gait_terms(jnp.array([[20.0]]), mean, sd)
    _, g_lo = gr.gait_terms(jnp.array([[1.0]]), mean, sd)
    assert float(g_hi[0, 0]) == pytest.approx(-(20 - 14))  # minus the excess over q_d + sigma
    assert float(g_lo[0, 0]) == pytest.approx(-(6 - 1))


def test_gait_reward_weights():
    angle = jnp.zeros((2, 4))
    mean = jnp.full((2, 4), 30.0)
    sd = jnp.full((2, 4), 5.0)
    total, f_part, g_part = gr.gait_reward(angle, mean, sd, [1.0, 0.0, 0.0, 0.0], 1.0, 0.01)
    assert float(g_part) == pytest.approx(2 * 0.01 * -25.0)  # two legs, hip flexion only
    assert float(total) == pytest.approx(float(f_part + g_part))


def test_squared_deviation_is_the_weighted_mean_of_the_squared_sd_distances():
    mean, sd = jnp.full((2, 4), 30.0), jnp.full((2, 4), 5.0)
    angle = mean + jnp.array([[5.0, 100.0, 10.0, 0.0], [-5.0, 100.0, 0.0, 0.0]])  # right, left leg
    # hip flexion 1 SD off on both legs, the knee 2 SD on the right; hip adduction's weight is 0
    deviation = gr.squared_deviation_sd(angle, mean, sd, [1.0, 0.0, 1.0, 1.0])
    assert float(deviation) == pytest.approx((1.0 + 1.0 + 4.0) / 6.0)


def test_desired_interpolates_between_2_percent_points():
    norm = gr.load_normative("free")
    mean, sd = gr.desired(norm, jnp.array([0.0, 3.0]))
    np.testing.assert_allclose(np.asarray(mean[0]), norm.mean[:, 0], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(mean[1]), 0.5 * (norm.mean[:, 1] + norm.mean[:, 2]), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(sd[1]), 0.5 * (norm.sd[:, 1] + norm.sd[:, 2]), rtol=1e-5)


def test_contact_phase_follows_heel_strikes():
    state = gr.init_phase(1.1)
    no, right = jnp.array([False, False]), jnp.array([True, False])
    for _ in range(55):  # 0.55 s
        state = gr.update_phase(state, no, 0.01)
    assert np.asarray(gr.contact_phase_pct(state)) == pytest.approx([50.0, 50.0], abs=1e-3)
    for _ in range(45):  # right heel strike after a 1.0 s stride
        state = gr.update_phase(state, no, 0.01)
    state = gr.update_phase(state, right, 0.01)
    assert float(state.time_since_strike[0]) == 0.0 and float(state.stride_time[0]) == pytest.approx(1.01)
    assert float(state.stride_time[1]) == pytest.approx(1.1)  # the left leg has not struck yet
    for _ in range(200):
        state = gr.update_phase(state, no, 0.01)
    assert np.asarray(gr.contact_phase_pct(state)) == pytest.approx([100.0, 100.0])  # held until next strike
    clock = gr.clock_phase_pct(jnp.asarray(0.375), 1.5)
    assert np.asarray(clock) == pytest.approx([25.0, 75.0])


def test_clinical_signs():
    from envs.leg_model import COORDINATES

    qadr = {c: i for i, c in enumerate(COORDINATES)}
    q = jnp.zeros(len(COORDINATES))
    q = q.at[qadr["knee_angle_r"]].set(-0.5).at[qadr["hip_flexion_l"]].set(0.2).at[qadr["ankle_angle_r"]].set(0.1)
    angles = np.asarray(gr.clinical_angles_deg(q, qadr))
    assert angles[0, gr.JOINTS.index("knee_flexion")] == pytest.approx(np.degrees(0.5), rel=1e-5)
    assert angles[1, gr.JOINTS.index("hip_flexion")] == pytest.approx(np.degrees(0.2), rel=1e-5)
    assert angles[0, gr.JOINTS.index("ankle_dorsiflexion")] == pytest.approx(np.degrees(0.1), rel=1e-5)


def _default_weights():
    from envs.l2m2019 import L2M2019Config

    c = L2M2019Config()
    return c, [c.w_hip_flexion, c.w_hip_adduction, c.w_knee, c.w_ankle]


@pytest.mark.parametrize("offset", [90.0, -90.0])
def test_bounded_g_keeps_an_alive_step_positive_far_outside_the_band(offset):
    """90 deg off on every joint at every phase: the paper's linear G part (~-0.42 per step) would
    cancel the alive bonus; the bounded one stays above -gait_G_max, so alive + R_g > 0."""
    c, weights = _default_weights()
    norm = gr.load_normative(c.gait_speed)
    for pct in np.arange(0.0, 100.0, 5.0):
        mean, sd = gr.desired(norm, jnp.array([pct, (pct + 50.0) % 100.0]))
        angle = mean + offset
        total, f_part, g_part = gr.gait_reward(angle, mean, sd, weights, c.w_F, c.w_G, c.gait_G_max)
        _, _, linear = gr.gait_reward(angle, mean, sd, weights, c.w_F, c.w_G)
        assert float(linear) < -c.alive_reward  # what the unbounded form gives
        assert np.float32(-c.gait_G_max) <= g_part < 0.0  # float32, as the env computes it
        assert float(f_part) >= 0.0 and float(total) == pytest.approx(float(f_part + g_part))
        assert c.alive_reward + float(total) > 0.0


def test_bounded_g_is_the_papers_linear_g_for_small_deviations():
    c, weights = _default_weights()
    mean, sd = jnp.full((2, 4), 20.0), jnp.full((2, 4), 5.0)
    previous = 0.0
    for excess in (0.5, 1.0, 2.0, 3.0):  # degrees outside the band on every joint
        angle = mean + sd + excess
        _, _, bounded = gr.gait_reward(angle, mean, sd, weights, c.w_F, c.w_G, c.gait_G_max)
        _, _, linear = gr.gait_reward(angle, mean, sd, weights, c.w_F, c.w_G)
        assert float(linear) == pytest.approx(-c.w_G * sum(weights) * 2 * excess)
        assert float(bounded) == pytest.approx(float(linear), rel=0.03)  # within 3 % of Eqs. 17-20
        assert float(bounded) < previous  # strictly monotone: a larger deviation still costs more
        previous = float(bounded)
    assert float(gr.bounded_penalty(jnp.asarray(0.0), 0.05)) == 0.0
    assert float(gr.bounded_penalty(jnp.asarray(-1e3), 0.05)) == pytest.approx(-0.05)
