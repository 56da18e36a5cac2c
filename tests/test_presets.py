"""The YAML presets in configs/ and the config loader."""

import json
from pathlib import Path

import pytest
import yaml

from atsd3_jax import load_config
from atsd3_jax.config import DEFAULT_RUN, PRESET_TRAIN_SIZES, differences, flatten, make_config, presets

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
# the paper's six algorithms (Fig. 8), one preset each
ALGORITHM_PRESETS = ["at_sd3", "sd3_ae", "sd3", "td3", "ddpg", "ppo"]
# train keys brax PPO has no use for (no replay buffer, no warm-up, no chunks: ppo.num_evals evaluates)
PPO_UNUSED_TRAIN_KEYS = {
    "train.replay_ratio",
    "train.steps_per_chunk",
    "train.buffer_capacity",
    "train.eval_every_chunks",
    "train.warmup_transitions",
    "train.checkpoint_every_chunks",
}


def _benchmark_script(name: str = "algorithm_comparison"):
    """benchmarks/<name>.py (Fig. 8's runs by default), loaded as a module."""
    from conftest import _load_benchmark

    return _load_benchmark(name)


def _comparison_script():
    return _benchmark_script()


def _train_differences(config, reference):
    return {k: v for k, v in differences(config, reference).items() if k.startswith("train.")}


@pytest.mark.parametrize("name", ["at_sd3", "at_sd3_paper", "sd3_ae", "sd3", "td3", "ddpg", "smoke"])
def test_presets_load(name):
    config = load_config(CONFIGS / f"{name}.yaml")
    assert config.env_name == "l2m2019"
    expected = {"at_sd3": "sd3", "at_sd3_paper": "sd3", "sd3_ae": "sd3", "smoke": "sd3"}.get(name, name)
    assert config.agent.algorithm == expected
    at_sd3 = name in ("at_sd3", "at_sd3_paper", "smoke")
    assert config.agent.attention == at_sd3
    assert config.agent.autoencoder == (at_sd3 or name == "sd3_ae")
    assert config.agent.param_noise == config.agent.actor_layer_norm == at_sd3


def test_the_default_preset_is_the_default_run():
    """`atsd3 train` and `atsd3 train --config configs/default.yaml` are the same run."""
    from atsd3_jax.cli import resolve_config

    preset = CONFIGS / "default.yaml"
    assert differences(resolve_config(preset, {}), resolve_config(None, {})) == {}
    assert DEFAULT_RUN == flatten(yaml.safe_load(preset.read_text()))  # the code reads the preset itself
    assert presets.presets_dir() == CONFIGS


def test_the_default_run_on_another_env_drops_its_leg_only_keys():
    """`atsd3 train env_name=pendulum` (no --config): AT_SD3 with Table 2's settings at the presets'
    sizes on the pendulum, without the leg's env config and gait adjustment's settings."""
    from atsd3_jax.cli import resolve_config

    config = resolve_config(None, {"env_name": "pendulum"})
    at_sd3 = yaml.safe_load((CONFIGS / "at_sd3.yaml").read_text())
    assert differences(config, make_config({**flatten(at_sd3), "env_name": "pendulum"})) == {}
    assert (config.agent.variant, config.agent.base_controller) == ("AT_SD3", "none")
    assert differences(resolve_config(None, {"env_name": "l2m2019"}), make_config(DEFAULT_RUN)) == {}


def test_the_default_run_is_fig8s_at_sd3_on_the_walking_leg_with_one_seed():
    """The default run is benchmarks/algorithm_comparison.py's AT_SD3 on ``--setup gait_adjust``
    (Table 2's learner over the planar reflex walker) with the presets' train sizes and one seed."""
    from atsd3_jax.cli import parse_overrides

    argv = dict(_comparison_script().planned_runs(96_000, 3, "gait_adjust"))["at_sd3"]
    fig8 = load_config(CONFIGS.parent / argv[1], parse_overrides(argv[2:]))
    assert {k for k in differences(make_config(DEFAULT_RUN), fig8) if not k.startswith("train.")} == set()
    config = make_config(DEFAULT_RUN)
    assert (config.agent.variant, config.env.model) == ("AT_SD3+reflex", "planar")


def test_each_ablation_row_is_the_default_run_with_its_one_change():
    """benchmarks/ablation.py: the "all" row is Fig. 8's AT_SD3 on the walking leg (the same config),
    and every other row differs from it in exactly its own overrides."""
    from atsd3_jax.cli import parse_overrides, resolve_config

    ablation = _benchmark_script("ablation")
    rows = {name: resolve_config(None, parse_overrides(argv)) for name, argv in ablation.planned_runs(96_000, 3)}
    fig8_argv = dict(_comparison_script().planned_runs(96_000, 3, "gait_adjust"))["at_sd3"]
    fig8 = load_config(CONFIGS.parent / fig8_argv[1], parse_overrides(fig8_argv[2:]))
    assert set(differences(rows["all"], fig8)) == {  # none of which changes the trajectory
        "train.checkpoint_every_chunks",
        "train.checkpoint_buffer",
        "train.keep_best",
    }
    for name, (overrides, what) in ablation.VARIANTS.items():
        assert set(differences(rows[name], rows["all"])) == set(overrides), name
        assert what


def test_the_ablation_table_has_a_row_per_variant_with_the_seeds_means():
    ablation = _benchmark_script("ablation")
    joints = {j: {"rmse_sd": 1.0 + i} for i, j in enumerate(ablation.JOINTS)}
    metrics = [joints, {j: {"rmse_sd": m["rmse_sd"] + 0.5} for j, m in joints.items()}]
    row = {"seeds": 2, "episodes_per_seed": 8, "survival_s_mean": 7.5, "survival_s_per_seed": [5.0, 10.0],
           "falls": 3, "walking_speed_mps": 1.4, "distance_m_per_seed": [7.0, 14.0],
           "eval_return_per_seed": [100.0, 200.0], "metrics_both_legs_per_seed_with_cycles": metrics}  # fmt: skip
    lines = ablation.markdown_table({"all": row}).splitlines()
    assert len(lines) == 2 + len(ablation.VARIANTS)
    assert lines[2] == ("| all | the default run | 7.50 (5.00, 10.00) | 3 / 16 | 10.5 | 1.40 | 150.0 "
                        "| 1.25 / 2.25 / 3.25 / 4.25 |")  # fmt: skip
    assert lines[3].startswith("| no_obs_norm |") and "not run" in lines[3]


def test_each_hold_row_is_the_default_run_itself_with_its_one_lever(tmp_path):
    """benchmarks/ablation.py --set hold (issue 32): the "all" row is the default run with 2 seeds,
    every other row differs from it in its lever's overrides alone, every lever is off in the
    default run; the table counts, per seed, the evaluations held after the first that walked all."""
    from atsd3_jax.cli import parse_overrides, resolve_config

    ablation = _benchmark_script("ablation")
    budget = DEFAULT_RUN["train.total_env_steps"]
    rows = {name: resolve_config(None, parse_overrides(argv))
            for name, argv in ablation.planned_runs(budget, 2, "hold")}  # fmt: skip
    assert set(differences(rows["all"], make_config(DEFAULT_RUN))) == {"train.num_seeds"}
    for name, (overrides, what) in ablation.HOLD_VARIANTS.items():
        assert set(differences(rows[name], rows["all"])) == set(overrides), name
        assert what
    metrics = tmp_path / "metrics.jsonl"
    walked = [[0.5, 0.0], [1.0, 0.25], [0.75, 1.0], [1.0, 1.0], [1.0, 0.5]]  # per evaluation, per seed
    metrics.write_text("".join(json.dumps({"chunk": i}) + "\n" + json.dumps({"eval/walked_per_seed": w}) + "\n"
                               for i, w in enumerate(walked)))  # fmt: skip
    assert ablation.evaluations_held(metrics) == [(3, 2), (2, 1)]
    joints = {j: {"rmse_sd": 1.0} for j in ablation.JOINTS}
    row = {"seeds": 2, "episodes_per_seed": 8, "survival_s_mean": 10.0, "survival_s_per_seed": [10.0, 10.0],
           "falls": 0, "walking_speed_mps": 1.4, "distance_m_per_seed": [14.0, 14.0],
           "eval_return_per_seed": [200.0, 200.0], "metrics_both_legs_per_seed_with_cycles": [joints, joints],
           "evaluations_held_per_seed": [(3, 2), (2, 1)]}  # fmt: skip
    lines = ablation.markdown_table({"rollback": row}, "hold").splitlines()
    assert len(lines) == 2 + len(ablation.HOLD_VARIANTS)
    assert lines[1].count("|") == lines[0].count("|")
    assert lines[2].startswith("| all |") and "not run" in lines[2] and lines[2].count("|") == lines[0].count("|")
    assert lines[4].startswith("| rollback |") and lines[4].endswith("| 2 of 3, 1 of 2 |")


@pytest.mark.parametrize("name", ALGORITHM_PRESETS)
def test_every_algorithm_preset_uses_the_presets_train_sizes(name):
    config = load_config(CONFIGS / f"{name}.yaml")
    different = _train_differences(config, make_config(PRESET_TRAIN_SIZES))
    if name == "ppo":
        different = {k: v for k, v in different.items() if k not in PPO_UNUSED_TRAIN_KEYS}
    assert different == {}
    default = _train_differences(make_config(DEFAULT_RUN), make_config(PRESET_TRAIN_SIZES))
    # the default run's, but its warm-up and its best policy kept
    assert default == {"train.warmup_actions": ("policy", "uniform"), "train.keep_best": (True, False)}


def test_the_paper_preset_is_at_sd3_with_table2s_buffer_and_a_longer_run():
    config = load_config(CONFIGS / "at_sd3_paper.yaml")
    assert differences(config, load_config(CONFIGS / "at_sd3.yaml")) == {
        "train.buffer_capacity": (5_000_000, 500_000),
        "train.total_env_steps": (1_000_000, 500_000),
    }


def test_table2_learning_rates():
    """Table 2: DDPG 0.01; TD3, SD3, SD3_AE, AT_SD3 and PPO 0.0001."""
    ddpg = load_config(CONFIGS / "ddpg.yaml").agent
    assert (ddpg.actor_learning_rate, ddpg.critic_learning_rate) == (0.01, 0.01)
    assert load_config(CONFIGS / "ppo.yaml").ppo.learning_rate == 1e-4
    for name in ("at_sd3", "at_sd3_paper", "sd3_ae", "sd3", "td3"):
        agent = load_config(CONFIGS / f"{name}.yaml").agent
        assert (agent.actor_learning_rate, agent.critic_learning_rate) == (1e-4, 1e-4), name


def test_overrides_win_over_the_file_and_defaults_stay_table2():
    config = load_config(CONFIGS / "at_sd3_paper.yaml", {"agent.batch_size": 64, "env.difficulty": 3})
    assert config.agent.batch_size == 64 and config.env.difficulty == 3
    assert (config.agent.softmax_beta, config.agent.num_noise_samples, config.train.buffer_capacity) == (
        0.05,
        50,
        5_000_000,
    )
    assert config.agent.ae_encoder_hidden == (256, 128, 64, 32, 16) and config.agent.ae_latent_size == 3


def test_bad_files_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope\.yaml"):
        load_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("agent:\n  batch_sise: 3\n")
    with pytest.raises(KeyError, match=r"agent\.batch_sise"):
        load_config(bad)
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="mapping"):
        load_config(bad)


def test_ppo_preset_and_the_agent_shorthand():
    config = load_config(CONFIGS / "ppo.yaml")
    assert config.agent.algorithm == "ppo" and config.ppo.num_evals == 20 and config.train.num_envs == 32
    assert load_config(None, {"agent": "td3"}).agent.algorithm == "td3"


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_preset_loads_and_is_in_the_cli_docs(path):
    """Every file in configs/ is a valid config (its keys and values checked) and the presets table
    of docs/cli.md names it."""
    load_config(path)
    rows = [line.split("|")[1] for line in (CONFIGS.parent / "docs" / "cli.md").read_text().splitlines()
            if line.startswith("| `")]  # fmt: skip
    assert any(f"`{path.stem}`" in first_cell for first_cell in rows), path.name


def test_every_config_key_is_documented():
    from atsd3_jax.config import Config, describe, make_config

    for config in (Config(), make_config({"env_name": "pendulum"})):
        undocumented = [key for key, _, doc in describe(config) if not doc]
        assert undocumented == [], undocumented


def test_config_round_trips_through_the_run_directory_form():
    from atsd3_jax.config import from_dict, to_dict

    config = load_config(CONFIGS / "at_sd3.yaml", {"env.difficulty": 3, "agent.actor_hidden": [64, 32]})
    assert from_dict(to_dict(config)) == config


def test_configs_saved_before_the_replay_ratio_read_as_the_runs_they_were():
    """A run directory of the code before issue 14 (updates per batched step, no normalisation,
    noise in action units) still loads, as that run."""
    from atsd3_jax.config import from_dict

    saved = yaml.safe_load((CONFIGS.parent / "benchmarks/results/comparison/runs/at_sd3/config.yaml").read_text())
    assert saved["train"]["updates_per_step"] == 1 and saved["agent"]["attention_stop_gradient"] is True
    config = from_dict(saved)
    assert config.train.replay_ratio * config.train.num_envs == 1
    assert not config.agent.normalize_observations and config.agent.noise_scale == "absolute"
    with pytest.raises(ValueError, match="attention_stop_gradient"):
        from_dict({**saved, "agent": {**saved["agent"], "attention_stop_gradient": False}})


@pytest.mark.parametrize("setup", ["paper", "gait_adjust", "gait_adjust_3d"])
def test_the_fig8_runs_share_one_set_up_and_budget(setup):
    """``benchmarks/algorithm_comparison.py``: the six algorithms' runs load, at one budget and on
    one env; with ``--setup gait_adjust`` every policy is a residual over the planar reflex walker,
    with ``gait_adjust_3d`` an offset of the 3-D walker's reflex parameters."""
    from atsd3_jax.cli import parse_overrides

    comparison = _comparison_script()
    runs = comparison.planned_runs(64_000, 3, setup)
    configs = {name: load_config(argv[1], parse_overrides(argv[2:])) for name, argv in runs}
    assert {c.agent.variant.split("+")[0] for c in configs.values()} == {
        "AT_SD3",
        "SD3_AE",
        "SD3",
        "TD3",
        "DDPG",
        "PPO",
    }
    assert {c.train.total_env_steps for c in configs.values()} == {64_000}
    assert len({c.env for c in configs.values()}) == 1
    adjust = load_config(comparison.SETUP_CONFIGS.get(setup, CONFIGS / "gait_adjust_planar.yaml"))
    for config in configs.values():
        if setup == "paper":
            assert config.agent.base_controller == "none" and config.env == make_config({}).env
        else:
            assert config.env == adjust.env and config.agent.base_controller == "reflex"
            assert config.agent.base_params == adjust.agent.base_params
            for key in ("base_mode", "base_fix_quirks", "residual_space", "residual_scale"):
                assert getattr(config.agent, key) == getattr(adjust.agent, key), key
            if config.agent.algorithm != "ppo":
                assert config.agent.residual_penalty == adjust.agent.residual_penalty
                # the critics-first warm-up lasts as many transitions as the preset's
                warmup = config.agent.actor_warmup_updates / config.train.replay_ratio
                assert warmup == adjust.agent.actor_warmup_updates / adjust.train.replay_ratio
    if setup != "paper":
        assert configs["at_sd3"].agent.param_noise_sigma == adjust.agent.param_noise_sigma
    if setup == "gait_adjust_3d":
        assert adjust.env.model == "3d" and adjust.agent.residual_space == "reflex_params"


def test_paper_mode_clones_the_reflex_walker_for_exactly_its_warmup():
    """configs/paper_mode_planar.yaml: AT_SD3 in excitations, its cloning-only updates the ones that
    fall inside the reflex walker's warm-up (from train.learning_starts to its end)."""
    config = load_config(CONFIGS / "paper_mode_planar.yaml")
    agent, train = config.agent, config.train
    assert agent.variant == "AT_SD3" and agent.base_controller == "none" and train.warmup_actions == "reflex"
    assert 0 <= train.learning_starts < train.warmup_transitions
    assert (train.warmup_transitions - train.learning_starts) * train.replay_ratio == agent.bc_warmup_updates
    assert agent.bc_weight > 0 and train.time_budget_s <= 3 * 3600
