"""The JAX reflex controller against osim-rl 3.0.11's own NumPy controller, and its interface.

``tests/data/reflex_reference.npz`` is made by ``tests/data/make_reflex_reference.py``: osim-rl's
files drive this env in closed loop; here the recorded observations go through the port.
"""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from atsd3_jax.agents import reflex

REFERENCE = Path(__file__).parent / "data" / "reflex_reference.npz"


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as f:
        data = {k: f[k] for k in f.files}
    return {str(name): {k.split("/", 1)[1]: v for k, v in data.items() if k.startswith(f"{name}/")}
            for name in data["names"]}  # fmt: skip


def run_sequence(controller, params, obs):
    state = controller.init(params)
    _, excitations = jax.jit(lambda s, o: jax.lax.scan(controller.step, s, o))(state, jnp.asarray(obs))
    return np.asarray(excitations)


@pytest.mark.parametrize("name", ["planar_params_2D", "3d_params_3D_init", "3d_perturbed", "3d_perturbed_fixed"])
def test_port_equals_osim_rl_on_recorded_sequences(reference, name):
    seq = reference[name]
    controller = reflex.ReflexController(str(seq["mode"]), fix_quirks=bool(seq["fix_quirks"]))
    out = run_sequence(controller, seq["params"], seq["obs"])
    ref = seq["excitations"]
    assert out.shape == ref.shape
    np.testing.assert_allclose(out, ref, atol=5e-6, rtol=0)  # measured: at most 9e-7
    assert len(ref) >= 50 and np.ptp(ref, axis=0).max() > 0.5  # the sequence exercises the controller


def test_reference_sequences_cover_the_gait(reference):
    """The planar sequence is osim-rl's controller walking this leg for 10 s (closed loop), so the
    comparison above runs through every phase of many steps."""
    planar = reference["planar_params_2D"]
    assert len(planar["obs"]) == 1000 and float(planar["distance"]) > 10.0
    load = planar["obs"][:, [253, 297]]  # vertical GRF of each foot (body weights)
    touchdowns = ((load[1:] > 0.1) & (load[:-1] <= 0.1)).sum(axis=0)
    assert touchdowns.min() >= 6


def test_the_two_quirks_change_the_output(reference):
    seq = reference["3d_perturbed_fixed"]
    quirky = run_sequence(reflex.ReflexController("3d"), seq["params"], seq["obs"])
    fixed = run_sequence(reflex.ReflexController("3d", fix_quirks=True), seq["params"], seq["obs"])
    hab_had = [0, 1, 11, 12]
    assert np.abs(quirky[:, hab_had] - fixed[:, hab_had]).max() > 1e-3  # alpha_f from the angle, not the rate


def test_bfsh_8_pg_reads_the_bfsh_8_dg_slot_unless_fixed():
    params = np.ones(46)
    params[reflex.PARAMS_INDEX["BFSH_8_PG"]] = 3.0
    k = reflex.PARAMS_INDEX["BFSH_8_PG"]
    assert float(reflex.ReflexController("3d").init(params).control[0, k]) == pytest.approx(1.0)
    assert float(reflex.ReflexController("3d", fix_quirks=True).init(params).control[0, k]) == pytest.approx(3.0)


def test_parameter_map_matches_set_control_params():
    state = reflex.ReflexController("3d").init(np.full(46, 2.0))
    c = dict(zip(reflex.PARAM_NAMES[:46], np.asarray(state.control[0]), strict=True))
    assert c["c0"] == pytest.approx(np.radians(2 * 20 + 55))
    assert c["knee_sw_tgt"] == pytest.approx(np.radians(2 * 20 + 120))
    assert c["theta_tgt_f"] == pytest.approx(np.radians(10.0))
    assert c["HAB_3_PG"] == pytest.approx(20.0)
    planar = reflex.ReflexController("2d").init(np.full(37, 2.0))
    assert np.all(np.asarray(planar.control[:, 37:]) == 0)


def test_per_leg_parameters_and_reset_phases():
    params = np.concatenate([np.ones(37), np.full(37, 2.0)])
    state = reflex.ReflexController("2d").init(params)
    assert float(state.control[0, 0]) != float(state.control[1, 0])
    phase = np.asarray(state.phase)
    assert phase[0, reflex.PHASES.index("ph_st")] and not phase[0, reflex.PHASES.index("ph_sw")]
    assert phase[1, reflex.PHASES.index("ph_sw")] and phase[1, reflex.PHASES.index("ph_sw_flex_k")]
    assert np.asarray(state.in_contact).tolist() == [True, False]


@pytest.mark.parametrize(
    ("mode", "params", "match"),
    [
        ("3d", np.ones(37), "takes 46 parameters"),
        ("2d", np.ones(46), "takes 37 parameters"),
        ("3d", np.r_[np.ones(45), np.nan], "finite"),
    ],
)
def test_bad_parameters_fail_before_compiling(mode, params, match):
    with pytest.raises(ValueError, match=match):
        reflex.ReflexController(mode).init(params)


def test_bad_mode():
    with pytest.raises(ValueError, match="one of 2d, 3d, 3d_steer"):
        reflex.ReflexController("4d")


@pytest.mark.parametrize("fix_quirks", [False, True])
def test_steering_at_zero_gains_is_the_3d_controller(reference, fix_quirks):
    """3d_steer with its six steering parameters at 0 gives osim-rl's 3-D controller, bit for bit."""
    seq = reference["3d_perturbed_fixed"]
    plain = run_sequence(reflex.ReflexController("3d", fix_quirks), seq["params"], seq["obs"])
    steer = reflex.ReflexController("3d_steer", fix_quirks)
    np.testing.assert_array_equal(run_sequence(steer, np.r_[seq["params"], np.zeros(6)], seq["obs"]), plain)


def test_steering_reads_the_heading_error_and_the_yaw_rate(reference):
    """The heading error is the angle of the map's centre velocity (left positive), the yaw rate
    pelvis vel[5]; each steering gain moves the muscles it feeds (HAB/HAD, and the hip for alpha)."""
    obs = np.zeros(339, np.float32)
    centre = 60  # map [0, 5, 5]; [1, 5, 5] is 121 further
    obs[centre], obs[121 + centre], obs[242 + 8] = 1.0, 1.0, 0.3
    s = reflex.ReflexController("3d_steer").sensors(obs)
    assert float(s["heading_error"]) == pytest.approx(np.pi / 4)
    assert float(s["yaw_rate"]) == pytest.approx(0.3)
    seq = reference["3d_perturbed_fixed"]
    base = np.r_[seq["params"], np.zeros(6)]
    steer = reflex.ReflexController("3d_steer", fix_quirks=True)
    plain = run_sequence(steer, base, seq["obs"])
    assert np.ptp(np.arctan2(seq["obs"][:, 181], seq["obs"][:, 60])) > 0 and np.ptp(seq["obs"][:, 250]) > 0
    hip, frontal = [2, 3, 13, 14], [0, 1, 11, 12]  # HFL, GLU / HAB, HAD of both legs
    for k, muscles in zip(reflex.STEERING, [hip, hip, frontal, frontal, frontal, frontal], strict=True):
        gains = base.copy()
        gains[k] = 1.0
        moved = np.abs(run_sequence(steer, gains, seq["obs"]) - plain).max(axis=0)
        assert moved[muscles].max() > 1e-3, reflex.PARAM_NAMES[k]


@pytest.mark.parametrize("fix_quirks", [False, True])
@pytest.mark.parametrize(("base", "extended"), [("3d_steer", "3d_yaw"), ("3d_yaw", "3d_phase")])
def test_an_extension_at_zero_is_the_controller_it_extends(reference, base, extended, fix_quirks):
    """3d_yaw with its four yaw-torque gains at 0 gives 3d_steer, and 3d_phase with its 55 phase
    offsets at 0 gives 3d_yaw, bit for bit (the base's own extension gains nonzero)."""
    seq = reference["3d_perturbed_fixed"]
    n_base, n_extended = reflex.NUM_PARAMS[base], reflex.NUM_PARAMS[extended]
    base_params = np.r_[seq["params"], np.linspace(-0.5, 0.5, n_base - len(seq["params"]))]
    expected = run_sequence(reflex.ReflexController(base, fix_quirks), base_params, seq["obs"])
    controller = reflex.ReflexController(extended, fix_quirks)
    assert controller.num_params == n_extended
    assert reflex.NUM_PARAMS["3d_phase"] == reflex.NUM_PARAMS["3d_yaw"] + len(reflex.FEEDFORWARD) == 111
    padded = np.r_[base_params, np.zeros(n_extended - n_base)]
    np.testing.assert_array_equal(run_sequence(controller, padded, seq["obs"]), expected)


def test_each_phase_offset_moves_its_muscle_in_its_part_of_the_gait_cycle_alone():
    """On a recorded 3-D sequence, one muscle's five offsets at +1 raise its excitation by
    ``FEEDFORWARD_SCALE`` at every step (bar the clip to [0.01, 1]) and no other muscle's; each
    offset alone moves it in its own part of the cycle, and the five parts tile every step."""
    with np.load(REFERENCE) as f:
        obs = f["3d_perturbed_fixed/obs"]
        base = np.r_[f["3d_perturbed_fixed/params"], np.zeros(10 + 55)]
    controller = reflex.ReflexController("3d_phase", fix_quirks=True)
    plain = run_sequence(controller, base, obs)
    vas = reflex.MUSCLES.index("VAS")
    columns = [vas, vas + len(reflex.MUSCLES)]  # right and left VAS
    first = reflex.PARAMS_INDEX[f"ff_VAS_{reflex.GAIT_PHASES[0]}"]
    raised = base.copy()
    raised[first : first + len(reflex.GAIT_PHASES)] = 1.0
    change = run_sequence(controller, raised, obs) - plain
    assert np.abs(np.delete(change, columns, axis=1)).max() == 0
    unclipped = (plain[:, columns] > 0.011) & (plain[:, columns] < 0.89)
    assert unclipped.mean() > 0.2
    np.testing.assert_allclose(change[:, columns][unclipped], reflex.FEEDFORWARD_SCALE, atol=1e-6)
    moved = []
    for k in range(len(reflex.GAIT_PHASES)):
        one = base.copy()
        one[first + k] = 1.0
        moved.append(np.abs(run_sequence(controller, one, obs) - plain)[:, columns] > 1e-6)
    moved = np.stack(moved)  # [phase, step, leg]
    assert (moved.sum(axis=0)[unclipped] == 1).all()  # exactly one part of the cycle per step and leg
    assert moved.any(axis=(1, 2)).all(), "every part of the cycle occurs in the sequence"


def test_the_yaw_torque_moves_the_ab_adductors_alone_with_opposite_signs_on_the_two_legs():
    """Each yaw-torque gain moves HAB/HAD and nothing else; with both feet loaded, both hips flexed
    and a yaw rate, the stance gain raises one leg's HAD and the other leg's HAB, and its opposite
    sign the other two."""
    yaw = reflex.ReflexController("3d_yaw", fix_quirks=True)
    base = np.r_[reflex.load_params("params_3D_cmaes"), np.zeros(10)]
    obs = np.zeros(339, np.float32)
    obs[60], obs[121 + 60], obs[242 + 8] = 1.0, 0.3, 0.5  # the target 0.29 rad to the left; yaw rate 0.5 rad/s
    legs = 242 + 9  # the two legs' 44-value blocks follow the pelvis's 9 values
    for leg, load in enumerate((1.0, 0.0)):  # right foot loaded (stance), left in swing
        obs[legs + leg * 44 + 2] = load
        obs[legs + leg * 44 + 4] = 0.4  # hip flexion (block: 3 GRF, then hip_abd, hip, knee, ankle)
        obs[legs + leg * 44 + 5] = -0.3  # knee
    hab_had = [0, 1, 11, 12]  # right HAB, HAD; left HAB, HAD
    _, plain = yaw.step(yaw.init(base), obs)
    for k in reflex.YAW_TORQUE:
        gains = base.copy()
        gains[k] = 2.0
        _, moved = yaw.step(yaw.init(gains), obs)
        change = np.abs(np.asarray(moved) - np.asarray(plain))
        assert change[hab_had].max() > 1e-3, reflex.PARAM_NAMES[k]
        assert np.delete(change, hab_had).max() == 0, reflex.PARAM_NAMES[k]
    obs[legs + 44 + 2] = 1.0  # both feet loaded: both legs in stance
    _, plain = yaw.step(yaw.init(base), obs)
    for gain, pushed, held in ((1.0, [1, 11], [0, 12]), (-1.0, [0, 12], [1, 11])):
        gains = base.copy()
        gains[reflex.PARAMS_INDEX["yaw_hip_st_DG"]] = gain
        _, moved = yaw.step(yaw.init(gains), obs)
        change = np.asarray(moved) - np.asarray(plain)
        assert change[pushed].min() > 1e-3 and np.all(change[held] == 0), (gain, change[hab_had])


def test_jit_and_vmap_over_parameters_and_envs(reference):
    """A population x envs batch is one program and gives each member's own sequence."""
    seq = reference["3d_perturbed"]
    controller = reflex.ReflexController("3d")
    obs = np.asarray(seq["obs"][:40])
    population = np.stack([seq["params"], reflex.load_params("params_3D_init")])
    envs_obs = np.stack([obs, obs[::-1]])  # [E, T, O]

    def one(params, obs):
        return jax.lax.scan(controller.step, controller.init(params), obs)[1]

    batched = jax.jit(jax.vmap(jax.vmap(one, in_axes=(None, 0)), in_axes=(0, None)))(population, envs_obs)
    assert batched.shape == (2, 2, 40, 22)
    for p in range(2):
        for e in range(2):
            np.testing.assert_allclose(batched[p, e], run_sequence(controller, population[p], envs_obs[e]), atol=1e-6)


def test_parameter_files_round_trip(tmp_path):
    assert reflex.load_params("params_2D").shape == (37,)
    p3 = reflex.load_params("params_3D_init")
    np.testing.assert_array_equal(p3[:37], reflex.load_params("params_2D"))
    np.testing.assert_array_equal(p3[37:], np.ones(9))
    path = tmp_path / "params_3D_test.txt"
    reflex.save_params(path, p3 * 1.5)
    np.testing.assert_array_equal(np.loadtxt(path), p3 * 1.5)  # what osim-rl's np.loadtxt reads
    with pytest.raises(FileNotFoundError, match="not found"):
        reflex.load_params(tmp_path / "missing.txt")
