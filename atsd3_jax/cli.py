"""The ``atsd3`` command line: ``train``, ``show-config``, ``evaluate``, ``compare``, ``report``, ``render``
and ``fidelity``."""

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
    """A preset file with overrides, or, without a file, the embedded default run with them (on
    another env than the leg, the default run without gait adjustment: ``config.default_run``)."""
    from atsd3_jax.config import default_run, load_config

    if config_file is not None:
        return load_config(config_file, overrides)
    return load_config(None, {**default_run(overrides.get("env_name", "l2m2019")), **overrides})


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
    from atsd3_jax.training import runtime

    if args.cpu_devices > 1:
        runtime.set_host_device_count(args.cpu_devices)
    if args.compilation_cache != "off":
        cache = runtime.enable_compilation_cache(args.compilation_cache or None)
        print(f"compilation cache: {cache}", file=sys.stderr, flush=True)


def _train(args: argparse.Namespace) -> int:
    from atsd3_jax.training.run_dir import resume_config

    overrides = _config_step(parse_overrides, args.overrides)
    if args.resume is not None:
        if args.config is not None or args.run_dir is not None:
            raise UsageError("--resume continues a run with its saved config: it does not take --config/--run-dir")
        _config_step(resume_config, args.resume, overrides)  # refuse bad overrides before JAX starts
        _start_jax(args)
        from atsd3_jax.training.run import resume_run

        _, code = resume_run(args.resume, overrides)
        return code
    config = _config_step(resolve_config, args.config, overrides)
    run_dir = args.run_dir
    if run_dir is None:
        name = args.config.stem if args.config is not None else "default"
        run_dir = Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    _start_jax(args)
    from atsd3_jax.training.run import start_run

    _, code = start_run(config, run_dir)
    return code


def _show_config(args: argparse.Namespace) -> int:
    from atsd3_jax.config import to_dict

    if args.resume is not None:
        from atsd3_jax.training.run_dir import resume_config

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


def _open_run(path: Path) -> None:
    """Refuse a path that is not a run directory before JAX starts."""
    from atsd3_jax.training.run_dir import RunDir

    RunDir.open(path)


def _evaluate(args: argparse.Namespace) -> int:
    _open_run(args.run_dir)
    _start_jax(args)
    from atsd3_jax.analysis.evaluation import evaluate_run

    evaluate_run(args.run_dir, args.episodes, args.seconds, args.seed, args.checkpoint, args.speed)
    return 0


def _opensim(args: argparse.Namespace) -> int:
    _open_run(args.run_dir)
    _start_jax(args)
    from atsd3_jax.analysis.opensim import compare_run

    summary = compare_run(args.run_dir, args.checkpoint, args.seconds, args.episodes, args.seed, args.python)
    return 0 if summary["walked_opensim"] == summary["episodes"] or args.seconds < 10 else 1


def _compare(args: argparse.Namespace) -> int:
    from atsd3_jax.analysis.compare import compare_runs

    compare_runs(args.run_dirs, args.out, args.label, args.smooth)
    return 0


def _compare_gait(args: argparse.Namespace) -> int:
    from atsd3_jax.analysis.compare import compare_gait, format_gait_comparison

    rows = compare_gait(args.run_dirs, args.label)
    print(format_gait_comparison(rows))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


def _report(args: argparse.Namespace) -> int:
    _open_run(args.run_dir)
    _start_jax(args)
    from atsd3_jax.analysis.report import write_report

    write_report(args.run_dir, args.out, episodes=args.episodes, seconds=args.seconds)
    return 0


def _render(args: argparse.Namespace) -> int:
    _open_run(args.run_dir)
    _start_jax(args)
    from atsd3_jax.analysis import render
    from atsd3_jax.analysis.evaluation import gait_env, record_rollout
    from atsd3_jax.training.run import load_policy

    policy = load_policy(args.run_dir, seed=args.seed, checkpoint=args.checkpoint)
    env = gait_env(policy)
    record = record_rollout(policy, 1, args.seconds, seed=args.episode_seed)
    frames = render.frames_from_record(env, record, 0, args.fps, args.width, args.height)
    out = render.write_video(args.out, frames, args.fps)
    alive = record["alive"][:, 0]
    fell = "" if alive.all() else f" (fell after {alive.sum() * env.dt:.2f} s)"
    print(f"wrote {out}: {len(frames)} frames at {args.fps} fps{fell}")
    return 0


def _eval_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=8, help="envs rolled out together (default 8)")
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each rollout in s (default 10)")


def _checkpoint_arg(text: str) -> int | str:
    if text == "best":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a checkpoint number or 'best'") from None


def _policy_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run directory of `atsd3 train`")
    parser.add_argument("--seed", type=int, default=0, help="which seed of a multi-seed run (default 0)")
    parser.add_argument("--checkpoint", type=_checkpoint_arg, default=None, metavar="N|best",
                        help="checkpoint number, or best (the best in-training evaluation, train.keep_best); "
                             "default: the last")  # fmt: skip


def _command(sub, name: str, help_line: str, description: str) -> argparse.ArgumentParser:
    """A subcommand whose description is filled to the help width."""
    return sub.add_parser(name, help=help_line, description=textwrap.fill(description, CONFIG_HELP_WIDTH))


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
            "--resume continues from the last checkpoint. Presets in configs/: at_sd3 (the default run), "
            "at_sd3_paper, sd3_ae, sd3, td3, ddpg, ppo, gait_adjust_planar, reflex_planar, reflex_3d, smoke.",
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

    ev = _command(
        sub,
        "evaluate",
        "gait-cycle metrics of a run's policy against the normative data (the paper's Tables 3-4)",
        "Roll out the run's deterministic policy, cut each leg's trajectory into gait cycles at heel "
        "strike, and compare the mean cycle of hip ad/abduction, hip flexion, knee and ankle with the "
        "Schwartz et al. 2008 curves (RMSE, MAE in degrees and normative SDs, time inside +/-1 SD); "
        "also walking speed vs target, cadence, step length, stance, survival and falls. Writes "
        "RUN_DIR/eval/gait_metrics.json and eval/rollout.npz (eval/seed<k>/ for --seed k > 0).",
    )
    _policy_args(ev)
    _eval_args(ev)
    ev.add_argument("--speed", default=None, help="normative speed group (default: the run's env.gait_speed)")
    _runtime_args(ev)
    ev.set_defaults(func=_evaluate)

    osim = _command(
        sub,
        "opensim",
        "the run's whole controller in OpenSim's L2M2019Env beside the same episode here",
        "Run the run's whole controller (the reflex base, the residual and the action repeat folded in) in "
        "OpenSim 4.6 through osim-rl 3.0.11's L2M2019Env (its own venv: make opensim), with the run's model, "
        "init_pose and difficulty (0), from the same perturbed starts (env.init_qpos_noise) as the same "
        "episodes in this project's env; print survival, distance, speed and the joint-angle RMSE between "
        "the two sims per episode, and write RUN_DIR/eval/opensim.json. Exit status 1 when a 10 s episode "
        "falls in OpenSim.",
    )
    _policy_args(osim)
    osim.add_argument("--episodes", type=int, default=1, help="episodes, one after the other (default 1)")
    osim.add_argument("--seconds", type=float, default=10.0, help="length of each episode in s (default 10)")
    osim.add_argument("--python", type=Path, default=None,
                      help="the OpenSim venv's Python (default $ATSD3_OPENSIM_PYTHON, else .venv-opensim)")  # fmt: skip
    _runtime_args(osim)
    osim.set_defaults(func=_opensim)

    cmp = _command(
        sub,
        "compare",
        "learning curves of several runs, mean over seeds +/- SD (the paper's Fig. 8)",
        "Plot training return vs episodes, env steps and wall time, and evaluation return vs env steps "
        "and wall time, per group (a run's algorithm variant, or --label), with the mean over seeds and a "
        "+/-SD band; runs with the same label pool their seeds. Writes PNG and SVG figures and "
        "comparison.json to --out and prints a summary table.",
    )
    cmp.add_argument("run_dirs", type=Path, nargs="+", metavar="RUN_DIR")
    cmp.add_argument("--out", type=Path, required=True, help="directory for the figures and comparison.json")
    cmp.add_argument("--label", action="append", default=None, help="a label per run, in order (default: variant)")
    cmp.add_argument("--smooth", type=int, default=5, help="moving mean over this many chunks (default 5; 1: raw)")
    cmp.set_defaults(func=_compare)

    cg = _command(
        sub,
        "compare-gait",
        "evaluated gaits side by side: survival, speed, symmetry, metabolic proxy, joint RMSE",
        "Read each run's eval/gait_metrics.json (atsd3 evaluate) and print survival, falls, walking speed, "
        "the step-length symmetry index, the metabolic proxy per step and per metre, and the joint RMSE in "
        "normative SDs (both legs' cycles), then each run's ratios to the first run's: an assisted patient "
        "against the unassisted one and the healthy leg, say.",
    )
    cg.add_argument("run_dirs", type=Path, nargs="+", metavar="RUN_DIR")
    cg.add_argument("--label", action="append", default=None, help="a label per run, in order (default: its name)")
    cg.add_argument("--json", type=Path, default=None, help="also write the rows as JSON here")
    cg.set_defaults(func=_compare_gait)

    rep = sub.add_parser(
        "report",
        help="one self-contained report.html: config, curves, gait table, figures, speed",
        description="Write RUN_DIR/report.html (evaluates the run first if it has no eval/gait_metrics.json).",
    )
    rep.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    rep.add_argument("--out", type=Path, default=None, help="where to write the page (default RUN_DIR/report.html)")
    _eval_args(rep)
    _runtime_args(rep)
    rep.set_defaults(func=_report)

    ren = _command(
        sub,
        "render",
        "an MP4 of the policy walking (offscreen MuJoCo, tracking camera, muscles by activation)",
        "Render one deterministic rollout offscreen with mujoco.Renderer and write it with mediapy. Needs "
        "an offscreen OpenGL backend: EGL (apt install libegl1 libgl1-mesa-dri) or OSMesa (apt install "
        "libosmesa6); MUJOCO_GL picks one, else EGL then OSMesa are tried.",
    )
    _policy_args(ren)
    ren.add_argument("--seconds", type=float, default=10.0, help="rollout length in s (default 10)")
    ren.add_argument("--out", type=Path, default=Path("walk.mp4"), help="video file (default walk.mp4)")
    ren.add_argument("--fps", type=int, default=30)
    ren.add_argument("--width", type=int, default=640)
    ren.add_argument("--height", type=int, default=480)
    ren.add_argument("--episode-seed", type=int, default=0, help="PRNG seed of the episode (target field)")
    _runtime_args(ren)
    ren.set_defaults(func=_render)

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
    # light: the help, the config checks and the errors below import neither JAX nor MuJoCo
    from atsd3_jax.errors import CheckpointError, EvaluationError, RenderError, RunError

    if args.command == "render":  # MuJoCo reads MUJOCO_GL when it is first imported
        from atsd3_jax.analysis.render import choose_gl_backend

        try:
            print(f"OpenGL backend: {choose_gl_backend()}", file=sys.stderr)
        except RenderError as error:
            print(f"atsd3: error: {error}", file=sys.stderr)
            return 2

    try:
        return args.func(args)
    except (UsageError, RunError, CheckpointError, EvaluationError, RenderError, FileNotFoundError) as error:
        print(f"atsd3: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
