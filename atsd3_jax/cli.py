"""The ``atsd3`` command line: ``train``, ``show-config`` and ``fidelity``."""

from __future__ import annotations

import argparse
import json
import os
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import yaml

CONFIG_HELP_WIDTH = 100
CONFIG_ERRORS = (KeyError, TypeError, ValueError, FileNotFoundError)


class UsageError(Exception):
    """Bad arguments or config: reported in one line, exit code 2."""


def _config_step(fn, *args):
    """Run a config-resolving step; its errors become UsageError (one line, no traceback)."""
    try:
        return fn(*args)
    except CONFIG_ERRORS as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else str(error)
        raise UsageError(message) from None


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["agent.batch_size=64", "agent.actor_hidden=[64,64]"]`` -> a dict; values read as YAML
    (numbers such as ``1e6`` included), so ``true``, ``3``, ``0.5``, ``[1, 2]`` and words work."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"expected key=value, got {item!r} (see `atsd3 train --help` for the keys)")
        try:
            value = yaml.safe_load(text) if text else ""
        except yaml.YAMLError:
            value = text
        if isinstance(value, str):
            try:
                number = float(value)
                value = int(number) if number.is_integer() and "." not in value else number
            except ValueError:
                pass
        out[key.strip()] = value
    return out


def resolve_config(config_file: Path | None, overrides: dict[str, Any]):
    """A preset file with overrides, or, without a file, the embedded default run with them."""
    from atsd3_jax.config import DEFAULT_RUN, load_config

    if config_file is not None:
        return load_config(config_file, overrides)
    return load_config(None, {**DEFAULT_RUN, **overrides})


def config_reference() -> str:
    """Every config key with the default run's value and its meaning (for --help)."""
    from atsd3_jax.config import DEFAULT_RUN, describe, make_config

    lines = [
        "config keys (key=value; the values of the default run, which presets and overrides replace;",
        "the env section is l2m2019's: env_name=pendulum has max_torque, max_speed, ctrl_dt, gravity,",
        "mass, length, episode_steps):",
    ]
    for key, value, doc in describe(make_config(DEFAULT_RUN)):
        shown = json.dumps(list(value) if isinstance(value, tuple) else value)
        head = f"  {key}={shown}"
        if doc:
            wrapped = textwrap.wrap(doc, CONFIG_HELP_WIDTH - 8)
            lines.append(head)
            lines.extend(f"        {w}" for w in wrapped)
        else:
            lines.append(head)
    return "\n".join(lines)


def _start_jax(args: argparse.Namespace) -> None:
    from atsd3_jax import runtime

    if args.cpu_devices > 1:
        runtime.set_host_device_count(args.cpu_devices)
    if args.compilation_cache != "off":
        cache = runtime.enable_compilation_cache(args.compilation_cache or None)
        print(f"compilation cache: {cache}", file=sys.stderr, flush=True)


def _train(args: argparse.Namespace) -> int:
    from atsd3_jax import run as runs

    overrides = _config_step(parse_overrides, args.overrides)
    if args.resume is not None:
        if args.config is not None or args.run_dir is not None:
            raise UsageError("--resume continues a run with its saved config: it does not take --config/--run-dir")
        _config_step(runs.resume_config, args.resume, overrides)  # refuse bad overrides before JAX starts
        _start_jax(args)
        _, code = runs.resume_run(args.resume, overrides)
        return code
    config = _config_step(resolve_config, args.config, overrides)
    run_dir = args.run_dir
    if run_dir is None:
        name = args.config.stem if args.config is not None else "default"
        run_dir = Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    _start_jax(args)
    _, code = runs.start_run(config, run_dir)
    return code


def _show_config(args: argparse.Namespace) -> int:
    from atsd3_jax.config import to_dict

    if args.resume is not None:
        from atsd3_jax.run import resume_config

        config = _config_step(resume_config, args.resume, _config_step(parse_overrides, args.overrides))
    else:
        config = _config_step(resolve_config, args.config, _config_step(parse_overrides, args.overrides))
    values = to_dict(config)
    print(json.dumps(values, indent=1) if args.json else yaml.safe_dump(values, sort_keys=False), end="")
    return 0


def _fidelity(args: argparse.Namespace) -> int:
    from envs.model import fidelity

    report = fidelity.report()
    fidelity.print_report(report)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0 if report["targets_met"] else 1


def build_parser(with_reference: bool = True) -> argparse.ArgumentParser:
    reference = config_reference() if with_reference else ""
    raw = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(
        prog="atsd3",
        description="AT_SD3 gait adjustment on the MJX rebuild of the osim-rl L2M2019 22-muscle leg.",
        epilog=reference,
        formatter_class=raw,
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    train = sub.add_parser(
        "train",
        help="train (no arguments: the default AT_SD3 run on the leg, about 30 min on 2 CPU cores)",
        description=textwrap.fill(
            "Train AT_SD3, SD3_AE, SD3, TD3, DDPG (the SD3-family learner) or PPO (brax) on an env. "
            "Writes a run directory: config.yaml/json, metrics.jsonl, console.log, checkpoints/. "
            "Ctrl-C (SIGINT) or SIGTERM saves a checkpoint after the chunk in flight and stops; "
            "--resume continues from the last checkpoint. Presets in configs/: at_sd3, sd3_ae, sd3, td3, "
            "ddpg, ppo, smoke.",
            CONFIG_HELP_WIDTH,
        ),
        epilog=reference,
        formatter_class=raw,
    )
    train.add_argument("--config", type=Path, default=None, help="a YAML preset (configs/*.yaml)")
    train.add_argument("--run-dir", type=Path, default=None, help="where to write the run (default runs/<name>-<time>)")
    train.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="RUN_DIR",
        help="continue this run from its last checkpoint; only run-length, evaluation, checkpoint and "
        "logging keys may be overridden (train.total_env_steps extends a finished run)",
    )
    _runtime_args(train)
    train.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides (listed below)")
    train.set_defaults(func=_train)

    show = sub.add_parser(
        "show-config",
        help="print the resolved config (YAML, or --json)",
        description="Print the config `atsd3 train` would run with the same arguments.",
        epilog=reference,
        formatter_class=raw,
    )
    show.add_argument("--config", type=Path, default=None, help="a YAML preset (configs/*.yaml)")
    show.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR", help="a run's saved config")
    show.add_argument("--json", action="store_true", help="print JSON instead of YAML")
    show.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides")
    show.set_defaults(func=_show_config)

    fid = sub.add_parser(
        "fidelity",
        help="measure the MJCF leg against OpenSim (geometry at reference poses, dynamics replays)",
        description="Geometry and dynamics fidelity of the MJCF leg against the OpenSim original.",
    )
    fid.add_argument("--json", type=Path, default=None, help="also write the report as JSON here")
    fid.set_defaults(func=_fidelity)
    return parser


def _runtime_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--compilation-cache",
        default=os.environ.get("ATSD3_JAX_CACHE", ""),
        metavar="DIR|off",
        help="JAX's persistent compilation cache (default $ATSD3_JAX_CACHE or ~/.cache/atsd3_jax/jax); "
        "'off' disables it",
    )
    parser.add_argument(
        "--cpu-devices",
        type=int,
        default=1,
        metavar="N",
        help="split the CPU into N XLA devices and shard the env batch and replay buffer over them (default 1)",
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    wants_help = any(a in ("-h", "--help") for a in argv)
    parser = build_parser(with_reference=wants_help)
    args = parser.parse_args(argv)
    from atsd3_jax.checkpoint import CheckpointError
    from atsd3_jax.run import RunError

    try:
        return args.func(args)
    except (UsageError, RunError, CheckpointError) as error:
        print(f"atsd3: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
