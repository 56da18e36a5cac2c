"""The recorded benchmark figures (benchmarks/results/*.json) against the issues' targets.

Not a test: speed is measured by the benchmark scripts, and this only re-reads what they recorded,
so each figure stays visible next to its target ("no" with the reason where a target is known not
to be reached yet) until a new measurement reaches it. Prints one table row per record and writes
nothing.

    python benchmarks/check_records.py                   # benchmarks/results
    python benchmarks/check_records.py --results DIR

Exit status: 0 whether or not the targets are met; 1 when a record file is missing or malformed
(each one named on stderr).
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


class RecordError(Exception):
    """A record file is missing or malformed; the message names it."""


class Records:
    """Reads record files from one directory, remembering the last one read (for error messages)."""

    def __init__(self, root: Path):
        self.root = root
        self.last: Path | None = None

    def json(self, name: str):
        path = self.root / name
        self.last = path
        if not path.is_file():
            raise RecordError(f"missing record file {path}")
        try:
            return json.loads(gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:  # gzip's BadGzipFile is an OSError
            raise RecordError(f"malformed record file {path}: {error}") from None

    def require(self, name: str) -> None:
        """A record that is a file other than JSON (a figure): it must exist."""
        path = self.root / name
        self.last = path
        if not path.is_file():
            raise RecordError(f"missing record file {path}")


@dataclass(frozen=True)
class Check:
    record: str  # the record file(s)
    target: str  # the target, in words
    measure: Callable[[Records], tuple[str, bool]]  # -> (the recorded figure, met)
    known: str = ""  # why a target is not met yet (printed with "no")


RECORDS_LIMIT_BYTES = 15_000_000  # issue 34


def _records_size(r: Records) -> tuple[str, bool]:
    """Issue 34: the records on disk as ``du -s`` counts them (whole blocks, files and directories),
    which small files make larger than their bytes (``du -sb``)."""
    entries = [r.root, *r.root.rglob("*")]
    disk = sum(p.lstat().st_blocks * 512 for p in entries)
    size = sum(p.lstat().st_size for p in entries)
    files = sum(p.is_file() for p in entries)
    return (
        f"{disk / 1e6:.2f} MB on disk ({disk:,} B; {size / 1e6:.1f} MB of bytes) in {files} files",
        disk < RECORDS_LIMIT_BYTES,
    )


def _env_speed(r: Records) -> tuple[str, bool]:
    steps = r.json("env_speed.json")["mjx_env_steps_per_s"]
    return f"{steps:,.0f} control steps/s", steps >= 1740


def _learner_speed_variants(r: Records) -> tuple[str, bool]:
    record = r.json("learner_speed.json")
    keys = ("sd3_updates_per_s", "td3_updates_per_s", "ddpg_updates_per_s", "torch_sd3_updates_per_s")
    positive = all(record[key] > 0 for key in keys)
    chunk = record["chunk"]
    ok = positive and chunk["buffer_gib"] > 6.7 and chunk["env_steps_per_s"] > 0 and chunk["compile_s"] > 0
    figure = (
        f"{sum(record[k] > 0 for k in keys)} of 4 variants; chunk: buffer {chunk['buffer_gib']:.2f} GiB, "
        f"{chunk['env_steps_per_s']:.0f} env steps/s, compile {chunk['compile_s']:.0f} s"
    )
    return figure, ok


def _sd3_vs_torch(r: Records) -> tuple[str, bool]:
    ratio = r.json("learner_speed.json")["sd3_vs_torch"]
    return f"{ratio:.2f}x", ratio >= 5.0


def _at_sd3_vs_sd3(r: Records) -> tuple[str, bool]:
    ratio = r.json("learner_speed_at_sd3.json")["at_sd3_vs_sd3"]
    return f"{ratio:.2f}x", ratio >= 0.5


COMPARISON_FIGURES = ("train_return_vs_episodes", "eval_return_vs_env_steps", "eval_return_vs_wall_s")


def _comparison(r: Records) -> tuple[str, bool]:
    summary = r.json("comparison/comparison.json")["summary"]
    for stem in COMPARISON_FIGURES:  # a record keeps its figures as PNG (ship_record.py --pack)
        r.require(f"comparison/{stem}.png")
    gait = r.json("comparison/gait_summary.json")
    algorithms = {"AT_SD3", "SD3_AE", "SD3", "TD3", "DDPG", "PPO"}
    budgets = {s["env_steps_per_seed"] for k, s in summary.items() if k != "PPO"}
    ok = (
        set(summary) == algorithms
        and all(s["seeds"] == 3 for s in summary.values())
        and budgets == {64_000}
        and summary.get("PPO", {}).get("env_steps_per_seed", 0) >= 64_000
        and set(gait) == set(summary)
        and all(g["seeds"] == 3 and g["episodes_per_seed"] == 8 for g in gait.values())
    )
    seeds = sorted({s["seeds"] for s in summary.values()})
    figure = (
        f"{len(summary)} algorithms, seeds {seeds}, budget {sorted(budgets)} "
        f"(PPO {summary.get('PPO', {}).get('env_steps_per_seed')}), gait for {len(gait)}, 6 figures"
    )
    return figure, ok


GAIT_JOINTS = {"hip_adduction": "hip ad/abduction", "hip_flexion": "hip flexion", "knee_flexion": "knee",
               "ankle_dorsiflexion": "ankle"}  # fmt: skip
# the latest gait-adjustment run's records, and those of its reflex walker alone (the unadjusted gait)
GAIT_ADJUST_LATEST = "gait_adjust/modulation"
GAIT_ADJUST_BASE = "reflex/planar_pace"


def _gait_records(r: Records, run: str, reference: str) -> tuple[dict, dict]:
    """The gait tables (``gait_metrics.json``) of a run and of the reference it is measured against."""
    return r.json(f"{run}/gait_metrics.json"), r.json(f"{reference}/gait_metrics.json")


def _walked(basics: dict) -> float:
    return (basics["episodes"] - basics["falls"]) / basics["episodes"]


def _rmse_ratios(run: dict, reference: dict, joints=GAIT_JOINTS) -> dict[str, float]:
    """Per joint: the run's RMSE (SD, both legs) / the reference's (nan where the run has no cycles)."""
    mean = run["metrics"].get("both") or {}
    return {j: mean.get(j, {}).get("rmse_sd", float("nan")) / reference["metrics"]["both"][j]["rmse_sd"]
            for j in joints}  # fmt: skip


def _gait_adjustment(r: Records) -> tuple[str, bool]:
    """Issue 14: survival, speed and joint RMSE against the reflex walker alone (16 x 10 s)."""
    run, alone = _gait_records(r, GAIT_ADJUST_LATEST, GAIT_ADJUST_BASE)
    basics = run["basics"]
    walked = _walked(basics)
    speed_error = abs(basics["walking_speed_mps"] - basics["target_speed_mps"])
    ratios = _rmse_ratios(run, alone)
    ok = walked >= 0.9 and speed_error <= 0.2 and all(x <= 0.5 for x in ratios.values())
    figure = (
        f"{walked:.0%} of {basics['episodes']} episodes walk 10 s (survival {basics['survival_s_mean']:.2f} s), "
        f"speed {speed_error:.2f} m/s off the target, RMSE / the reflex walker's: "
        + ", ".join(f"{GAIT_JOINTS[j]} {x:.2f}" for j, x in ratios.items())
    )
    return figure, ok


# the best AT_SD3 acting in the excitations directly (paper mode)
PAPER_MODE_LATEST = "paper_mode/at_sd3_dagger_freeze"


def _paper_mode(r: Records) -> tuple[str, bool]:
    """Issue 14: AT_SD3 in excitations, mean survival >= 5 s with forward progress (16 x 10 s)."""
    basics = r.json(f"{PAPER_MODE_LATEST}/gait_metrics.json")["basics"]
    ok = basics["survival_s_mean"] >= 5.0 and basics["forward_speed_mps"] >= 0.5
    figure = (
        f"survival {basics['survival_s_mean']:.2f} s mean over {basics['episodes']} episodes "
        f"({_walked(basics):.0%} walk 10 s), {basics['forward_speed_mps']:.2f} m/s forward"
    )
    return figure, ok


WALK3D = "walk3d"  # issue 31's shipped 3-D walker


def _walks_15_of_16(basics: dict) -> bool:
    """The 3-D issues' walking target: >= 15 of 16 episodes walk 10 s, at 1.2-1.5 m/s."""
    return basics["episodes"] - basics["falls"] >= 15 and 1.2 <= basics["walking_speed_mps"] <= 1.5


def _walk3d(r: Records) -> tuple[str, bool]:
    """Issue 31: the 3-D walker walks 10 s in >= 15 of 16 episodes at 1.2-1.5 m/s."""
    basics = r.json(f"{WALK3D}/gait_metrics.json")["basics"]
    walked = basics["episodes"] - basics["falls"]
    ok = _walks_15_of_16(basics)
    figure = (f"{walked} of {basics['episodes']} walk 10 s, {basics['survival_s_mean']:.2f} s mean survival, "
              f"{basics['walking_speed_mps']:.2f} m/s")  # fmt: skip
    return figure, ok


WALK3D_ROUTE = "reflex/walk3d_route"  # issue 31's 3-D walker found within the 3 h of search
WALK3D_ROUTE_CLOCK = "reflex/r3d_wheels_yaw/route.json"  # its route: commands, generations, clocks
SEARCH_BUDGET_MIN = 180.0


def _walk3d_within_3h(r: Records) -> tuple[str, bool]:
    """Issue 31: a 3-D walker found within 3 h of search on this machine (the route's clock from
    ``params_3D_cmaes``) walks 10 s in >= 15 of 16 episodes at 1.2-1.5 m/s."""
    basics = r.json(f"{WALK3D_ROUTE}/gait_metrics.json")["basics"]
    clock = r.json(WALK3D_ROUTE_CLOCK)["clock_min"]
    walked = basics["episodes"] - basics["falls"]
    ok = _walks_15_of_16(basics) and clock["to_15_of_16"] <= SEARCH_BUDGET_MIN
    figure = (f"{walked} of {basics['episodes']} walk 10 s at {basics['walking_speed_mps']:.2f} m/s after "
              f"{clock['to_15_of_16']:.1f} min of CMA-ES from params_3D_cmaes "
              f"({clock['to_15_of_16_with_params_3D_cmaes_search']:.1f} with that set's own search)")  # fmt: skip
    return figure, ok


ADJUST3D = "adjust3d"  # issue 33's 3-D gait adjustment
ADJUST3D_BASE = "reflex/walk3d_stage2"  # the 3-D walker it adjusted (walk3d before stage 3)


def _adjust3d(r: Records) -> tuple[str, bool]:
    """Issue 33: >= 15 of 16 walk 10 s at 1.2-1.5 m/s, RMSE <= 0.5x the 3-D walker's on all four joints."""
    run, alone = _gait_records(r, ADJUST3D, ADJUST3D_BASE)
    basics = run["basics"]
    walked = basics["episodes"] - basics["falls"]
    ratios = _rmse_ratios(run, alone)
    ok = _walks_15_of_16(basics) and all(x <= 0.5 for x in ratios.values())
    figure = (f"{walked} of {basics['episodes']} walk 10 s at {basics['walking_speed_mps']:.2f} m/s, RMSE / the "
              "3-D walker's: " + ", ".join(f"{GAIT_JOINTS[j]} {x:.2f}" for j, x in ratios.items()))  # fmt: skip
    return figure, ok


PAPER_MODE_HOLD = "paper_mode/hold/evaluations.json.gz"  # issue 32's 3 h paper-mode run, its evaluations
HOLD_HOURS = 3.0
HOLD_SLACK_HOURS = 0.05  # the last evaluation may come up to one evaluation interval (about 1 min) before the end


def _paper_mode_hold(r: Records) -> tuple[str, bool]:
    """Issue 32: the last three in-training evaluations of a 3 h paper-mode run each have a mean
    survival of at least 5 s."""
    data = r.json(PAPER_MODE_HOLD)
    rows = data["evaluations"]
    last = [row["survival_s_mean"] for row in rows[-3:]]
    hours = rows[-1]["wall_s"] / 3600
    since = next((k for k, row in enumerate(rows) if row["rollback_seeds"]), len(rows))  # the first rollback
    held = sum(row["survival_s_mean"] >= 5.0 for row in rows[since:])
    rollbacks = sum(bool(row["rollback_seeds"]) for row in rows)
    figure = (f"last three {' / '.join(f'{x:.2f}' for x in last)} s after {hours:.2f} h; {held} of "
              f"{len(rows) - since} evaluations >= 5 s from the first rollback on "
              f"({rollbacks} rollback{'' if rollbacks == 1 else 's'})")  # fmt: skip
    return figure, len(last) == 3 and min(last) >= 5.0 and hours >= HOLD_HOURS - HOLD_SLACK_HOURS


def _learner_bound(r: Records) -> tuple[str, bool]:
    """Issue 32: the SD3 and AT_SD3 updates at >= 70 % of the machine's measured matmul bound."""
    data = r.json("learner_speed_bound.json")
    shares = {alg: data[f"{alg}_of_bound"] for alg in ("sd3", "at_sd3")}
    figure = ", ".join(f"{alg.upper()} {share:.0%}" for alg, share in shares.items())
    figure += f" of {data['matmul_bound_flop_per_s'] / 1e9:.0f} GFLOP/s; {data['sd3_vs_torch']:.2f}x PyTorch"
    return figure, min(shares.values()) >= 0.7 and data["sd3_vs_torch"] >= 3.0


# the latest learned ankle assistance of the weak-plantarflexor patient, and the patient unassisted
EXO_WEAK_LATEST = "patients/exo_weak_plantarflexors"
EXO_WEAK_UNASSISTED = "patients/unassisted_weak_plantarflexors"


def _exo_weak_plantarflexors(r: Records) -> tuple[str, bool]:
    """Issue 15: the assisted patient walks 10 s in >= 90 % of 16 episodes, ankle RMSE <= 0.5x unassisted."""
    run, alone = _gait_records(r, EXO_WEAK_LATEST, EXO_WEAK_UNASSISTED)
    b = run["basics"]
    walked = _walked(b)
    ankle = run["metrics"]["both"]["ankle_dorsiflexion"]["rmse_sd"]
    ratio = _rmse_ratios(run, alone, ["ankle_dorsiflexion"])["ankle_dorsiflexion"]
    figure = f"{walked:.0%} of {b['episodes']} walk 10 s (unassisted {_walked(alone['basics']):.0%}), ankle RMSE "
    figure += f"{ankle:.2f} SD = {ratio:.2f}x unassisted"
    return figure, walked >= 0.9 and ratio <= 0.5


# the latest learned hip assistance of the healthy leg, and the leg without the device
EXO_HIP_LATEST = "patients/exo_hip_healthy"
EXO_HIP_UNASSISTED = "patients/unassisted_healthy"


# the wearer adapted (CMA-ES) to proportional hip assistance, and the same search without the device
EXO_HIP_COADAPT = "patients/exo_hip_coadapt"
EXO_HIP_COADAPT_UNASSISTED = "patients/exo_hip_coadapt_unassisted"


def _exo_hip_healthy(
    r: Records, latest: str = EXO_HIP_LATEST, unassisted: str = EXO_HIP_UNASSISTED
) -> tuple[str, bool]:
    """Issue 15: the hip exo cuts the metabolic proxy >= 15 % at the same speed (+/-0.1 m/s), RMSE no worse."""
    run, alone = _gait_records(r, latest, unassisted)
    b, u = run["basics"], alone["basics"]
    saving = 1.0 - b["metabolic_proxy"] / u["metabolic_proxy"]
    speed = b["walking_speed_mps"] - u["walking_speed_mps"]
    ratios = _rmse_ratios(run, alone)
    figure = (
        f"metabolic proxy {b['metabolic_proxy']:.4f} per step ({-saving:+.1%} against unassisted), "
        f"speed {speed:+.2f} m/s, RMSE / unassisted {min(ratios.values()):.2f}-{max(ratios.values()):.2f}, "
        f"{b['falls']} of {b['episodes']} fall"
    )
    return figure, saving >= 0.15 and abs(speed) <= 0.1 and all(x <= 1.0 for x in ratios.values())


# the latest learned assistance of the hemiparetic patient, and the patient's own walker without the device
EXO_HEMI_LATEST = "patients/exo_hemiparetic_right"
EXO_HEMI_UNASSISTED = "reflex/hemiparetic_right"


def _exo_hip_coadapt(r: Records) -> tuple[str, bool]:
    """Issue 15's hip target with the wearer adapted, against the same adaptation without the device."""
    return _exo_hip_healthy(r, EXO_HIP_COADAPT, EXO_HIP_COADAPT_UNASSISTED)


def _exo_hemiparetic_right(r: Records) -> tuple[str, bool]:
    """Issue 15: the step-length symmetry index >= 50 % better than unassisted, falling no more often."""
    run, alone = _gait_records(r, EXO_HEMI_LATEST, EXO_HEMI_UNASSISTED)
    b, u = run["basics"], alone["basics"]
    si, si_alone = b["step_length_symmetry_index"], u["step_length_symmetry_index"]
    figure = (
        f"step-length symmetry index {si:.1%} against {si_alone:.1%} unassisted ({si / si_alone:.2f}x), "
        f"{_walked(b):.0%} of {b['episodes']} walk 10 s (unassisted {_walked(u):.0%})"
    )
    return figure, si <= 0.5 * si_alone and b["falls"] <= u["falls"]


def _warm_start(r: Records) -> tuple[str, bool]:
    record = r.json("time_to_first_chunk.json")
    warm, cold = record["warm"]["time_to_first_chunk_s"], record["cold"]["time_to_first_chunk_s"]
    return f"warm {warm:.1f} s, cold {cold:.1f} s", warm <= 10.0 and cold <= 90.0


def _policy_start(r: Records) -> tuple[str, bool]:
    warm = r.json("time_to_first_chunk.json")["policy"]["warm"]
    figure = (f"load_policy {warm['load_policy_s']:.1f} s (process {warm['load_policy_process_s']:.1f} s); "
              f"atsd3 evaluate: rollout starts after {warm['evaluate_start_s']:.1f} s "
              f"(the whole command, one 0.01 s episode: {warm['evaluate_command_s']:.1f} s)")  # fmt: skip
    return figure, warm["load_policy_process_s"] <= 5.0 and warm["evaluate_start_s"] <= 5.0


CHECKS = (
    Check("env_speed.json", "issue 3: >= 1,740 control steps/s at batch 256 (MJX env, 2 cores)", _env_speed),
    Check(
        "learner_speed.json",
        "issue 4: SD3, TD3, DDPG and the PyTorch peer recorded; a Table 2 chunk with a > 6.7 GiB buffer",
        _learner_speed_variants,
    ),
    Check(
        "learner_speed.json",
        "issue 4: SD3 updates/s >= 5x the PyTorch peer, side by side",
        _sd3_vs_torch,
        known="measured SD3 JAX / PyTorch = 2.6x (benchmarks/HISTORY.md section 4), target 5x: "
        "the K = 50 target is float32 matmul-bound on 2 cores",
    ),
    Check(
        "learner_speed_at_sd3.json",
        "issue 5: AT_SD3 updates/s (10 pairs per state, batch 256) >= 0.5x plain SD3",
        _at_sd3_vs_sd3,
    ),
    Check(
        "comparison/*",
        "issue 7: the six algorithms, 3 seeds each, one budget (64,000; PPO >= that), figures and gait",
        _comparison,
    ),
    Check(
        "gait_adjust/*",
        "issue 14: AT_SD3 over the reflex walker within 2 h: >= 90 % of 16 episodes walk 10 s, speed "
        "within 0.2 m/s, joint RMSE (SD) <= 0.5x the reflex walker's on all four joints",
        _gait_adjustment,
        known="measured with the residual on the reflex parameters (the 2 h budget): 88 % walk, speed met, RMSE "
        "ratios 0.79 / 0.83 / 0.98 on hip flexion, knee, ankle (v3 on the excitations: 100 % walk, 0.96-1.00; "
        "with a 3x R_g weight: 100 % walk, 0.94-1.00; benchmarks/HISTORY.md section 9); the planar leg's hip "
        "adduction is locked, so its RMSE cannot fall there",
    ),
    Check(
        "paper_mode/*",
        "issue 14: AT_SD3 acting in the excitations (paper mode) within 3 h: mean survival >= 5 s over 16 "
        "episodes, >= 0.5 m/s forward",
        _paper_mode,
    ),
    Check(
        "patients/*",
        "issue 15: weak_plantarflexors with AT_SD3-learned ankle assistance (2 h): >= 90 % of 16 episodes walk "
        "10 s, ankle RMSE (SD) <= 0.5x the unassisted patient's",
        _exo_weak_plantarflexors,
        known="measured (the record: checkpoint 229, 59 min of the 2 h): 88 % walk (the strength-restoring base "
        "alone: 88 %), ankle RMSE 1.16x unassisted (base 1.28x); at the 2 h budget's end 75 % walk, 1.17x "
        "(benchmarks/HISTORY.md section 10); the unassisted RMSE is over 1.6 s of falling gait",
    ),
    Check(
        "patients/*",
        "issue 15: healthy with a bilateral hip exoskeleton, AT_SD3-learned (2 h): metabolic proxy >= 15 % below "
        "the leg without the device, at its speed +/-0.1 m/s, joint RMSE no worse",
        _exo_hip_healthy,
        known="measured (68 min of the 2 h): 0.1 % above unassisted, speed -0.05 m/s, RMSE 0.94-1.00x, 1 of 16 "
        "falls (benchmarks/HISTORY.md section 10); the reflex walker drives the muscles unchanged, so assistance "
        "saves only what the walker's feedback gives back",
    ),
    Check(
        "patients/*",
        "issue 15: healthy with a bilateral hip exoskeleton, the wearer adapted by CMA-ES to proportional "
        "assistance: metabolic proxy >= 15 % below the same adaptation without the device, +/-0.1 m/s, RMSE no worse",
        _exo_hip_coadapt,
        known="measured (60 generations per arm, seeds 0 / 1): +6.5 % / +11.5 % with the device's 8.5 kg, -5.6 % / "
        "-4.7 % massless, RMSE hip flexion 1.01x / 1.10x (benchmarks/HISTORY.md section 10); the search without "
        "the device alone cuts the proxy 43-48 % below params_2D_pace",
    ),
    Check(
        "patients/*",
        "issue 15: hemiparetic_right with AT_SD3-learned right-leg assistance (2 h): step-length symmetry index "
        ">= 50 % lower than the patient's own walker without the device, no more falls",
        _exo_hemiparetic_right,
        known="measured (65 min of the 2 h): symmetry index 17.3 % against 1.5 % unassisted (11.7x), 3 of 16 "
        "fall (unassisted 6, the device unpowered 8; benchmarks/HISTORY.md section 10); the patient's own per-leg "
        "walker already steps symmetrically, so the target asks for <= 0.74 %",
    ),
    Check(
        "walk3d/*",
        "issue 31: the 3-D walker walks 10 s in >= 15 of 16 episodes at 1.2-1.5 m/s (init_qpos_noise 0.02)",
        _walk3d,
        known="measured 2026-12-22: the 3d_yaw walker (the reflex controller with a yaw torque from its hip "
        "ab/adductors) 14 of 16, 1.23 m/s (benchmarks/HISTORY.md section 18)",
    ),
    Check(
        "reflex/walk3d_route/*",
        "issue 31: a 3-D walker found within 3 h of CMA-ES on this machine walks 10 s in >= 15 of 16 episodes "
        "at 1.2-1.5 m/s",
        _walk3d_within_3h,
        known="measured 2026-12-24: the first route's walker (walk3d) took 6.8 h; the second route's stage-2 "
        "walker 14 of 16 after 105.5 min (benchmarks/HISTORY.md sections 24-27)",
    ),
    Check(
        "adjust3d/*",
        "issue 33: AT_SD3 adjusting the 3-D walker within 3 h: >= 15 of 16 walk 10 s at 1.2-1.5 m/s, RMSE "
        "<= 0.5x the walker's on each of the four joints",
        _adjust3d,
        known="measured 2026-12-24 (configs/gait_adjust_3d.yaml, its 3 h): 14 of 16, 0.98-0.99x; the residual "
        "shrinks to 0.009 of its 0.2 bound and the policy stays on its base (benchmarks/HISTORY.md section 21)",
    ),
    Check(
        "paper_mode/hold/*",
        "issue 32: paper mode's last three in-training evaluations of a 3 h run each have a mean survival >= 5 s",
        _paper_mode_hold,
    ),
    Check(
        "learner_speed_bound.json",
        "issue 32: the SD3 and AT_SD3 updates at >= 70 % of the measured matmul bound, SD3 >= 3x PyTorch",
        _learner_bound,
        known="measured 2026-12-22: SD3 60-66 %, AT_SD3 69-70 %, 2.60-2.63x PyTorch (two runs; benchmarks/HISTORY.md "
        "section 18)",
    ),
    Check(
        "benchmarks/results/",
        "issue 34: the records under 15 MB (shipped policies their acting parameters and config only)",
        _records_size,
    ),
    Check(
        "time_to_first_chunk.json",
        "issue 16: `atsd3 train` (the default run) shows its first progress line within 10 s warm, 90 s cold",
        _warm_start,
        known="measured 2026-12-18 with the new default run (gait adjustment): cold 108.6 s; the former default "
        "in the same session 107.4 s, 83.4 s on 2026-12-16 (time_to_first_chunk_at_sd3.json; benchmarks/HISTORY.md "
        "section 6): the machine was about 30 % slower",
    ),
    Check(
        "time_to_first_chunk.json",
        "issue 16: load_policy and the start of `atsd3 evaluate` within 5 s warm",
        _policy_start,
        known="measured 2026-12-18: the rollout starts after 5.9 s; the former default in the same session "
        "5.5 s, 4.2 s on 2026-12-16 (benchmarks/HISTORY.md section 6): the machine was about 30 % slower",
    ),
)


def check(root: Path) -> tuple[list[tuple[str, str, str, str]], list[str]]:
    """(table rows: record, figure, target, met), error messages."""
    rows, errors = [], []
    records = Records(root)
    for c in CHECKS:
        try:
            figure, met = c.measure(records)
        except RecordError as error:
            errors.append(str(error))
            rows.append((c.record, "-", c.target, "error: record missing or malformed"))
            continue
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as error:
            message = f"malformed record file {records.last}: {type(error).__name__}: {error}"
            errors.append(message)
            rows.append((c.record, "-", c.target, "error: record missing or malformed"))
            continue
        verdict = "yes" if met else ("no (not met): " + c.known if c.known else "no (not met)")
        rows.append((c.record, figure, c.target, verdict))
    return rows, list(dict.fromkeys(errors))  # one message per file


def print_table(rows: list[tuple[str, str, str, str]]) -> None:
    print("| record | figure | target | met |")
    print("|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--results", type=Path, default=RESULTS, help="the records' directory (default benchmarks/results)"
    )
    args = parser.parse_args(argv)
    rows, errors = check(args.results)
    print_table(rows)
    met = sum(row[3] == "yes" for row in rows)
    print(f"\n{met} of {len(rows)} targets met")
    for message in errors:
        print(f"check_records: {message}", file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
