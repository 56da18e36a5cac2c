"""The YAML presets in configs/ and the config loader."""

from pathlib import Path

import pytest

from atsd3_jax import load_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize("name", ["at_sd3", "sd3_ae", "sd3", "td3", "ddpg", "smoke"])
def test_presets_load(name):
    config = load_config(CONFIGS / f"{name}.yaml")
    assert config.env_name == "l2m2019"
    expected = {"at_sd3": "sd3", "sd3_ae": "sd3", "smoke": "sd3"}.get(name, name)
    assert config.agent.algorithm == expected
    assert config.agent.attention == (name in ("at_sd3", "smoke"))
    assert config.agent.autoencoder == (name in ("at_sd3", "sd3_ae", "smoke"))
    assert config.agent.param_noise == config.agent.actor_layer_norm == (name in ("at_sd3", "smoke"))


def test_overrides_win_over_the_file_and_defaults_stay_table2():
    config = load_config(CONFIGS / "at_sd3.yaml", {"agent.batch_size": 64, "env.difficulty": 3})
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


def test_every_config_key_is_documented():
    from atsd3_jax.config import Config, describe, make_config

    for config in (Config(), make_config({"env_name": "pendulum"})):
        undocumented = [key for key, _, doc in describe(config) if not doc]
        assert undocumented == [], undocumented


def test_config_round_trips_through_the_run_directory_form():
    from atsd3_jax.config import from_dict, to_dict

    config = load_config(CONFIGS / "at_sd3.yaml", {"env.difficulty": 3, "agent.actor_hidden": [64, 32]})
    assert from_dict(to_dict(config)) == config
