"""Does a change to this sim make it predict OpenSim's outcomes better? (issue 31 section 3)

Each ``atsd3 opensim`` record in ``benchmarks/results/opensim/`` says, episode by episode, whether the
run's controller walked the whole episode in OpenSim. This script rolls the same controllers over the
same episodes here (``atsd3 evaluate``'s starts, as ``atsd3 opensim``'s) under the model as the run
has it and under each ``--variant`` (dotted ``env.`` overrides), and counts per variant the episodes
that walk and the episodes whose outcome (walk or fall) is OpenSim's:

    python benchmarks/opensim_outcomes.py --variant env.muscle_paths=walking_range \\
        --json benchmarks/results/opensim/outcomes_muscle_paths.json

A record whose run directory is not here (a local run) is skipped and named.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from atsd3_jax.analysis.records import write_json  # noqa: E402

RECORDS = ROOT / "benchmarks" / "results" / "opensim"


def with_env_overrides(policy, overrides: list[str]):
    """``policy`` acting in its run's env with ``env.KEY=VALUE`` overrides (the config checked)."""
    from atsd3_jax.cli import parse_overrides
    from atsd3_jax.config import make_config

    return dataclasses.replace(policy, config=make_config(parse_overrides(overrides), base=policy.config))


def outcomes_here(policy, episodes: int, seconds: float) -> dict:
    """Per episode (``atsd3 evaluate``'s starts): walked the whole ``seconds``, and survival (s)."""
    from atsd3_jax.analysis.evaluation import record_rollout
    from atsd3_jax.analysis.opensim import EPISODE_SEED

    alive = np.asarray(record_rollout(policy, episodes, seconds, EPISODE_SEED)["alive"])  # [T, B]
    up = [int(alive[:, i].argmin()) if not alive[:, i].all() else alive.shape[0] for i in range(episodes)]
    return {"walked": [bool(alive[:, i].all()) for i in range(episodes)],
            "survival_s": [round(u * 0.01, 2) for u in up]}  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variant", action="append", default=[], metavar="env.KEY=VALUE[,env.KEY=VALUE]",
                        help="a change to compare with the run's own env (repeatable; commas join)")  # fmt: skip
    parser.add_argument("--records", nargs="*", default=None, help="record names (default: every one)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    from atsd3_jax.training.run import load_policy
    from atsd3_jax.training.runtime import enable_compilation_cache

    enable_compilation_cache()
    variants = {"as the run": [], **{v: v.split(",") for v in args.variant}}
    paths = sorted(RECORDS.glob("*.json")) if args.records is None else [RECORDS / f"{n}.json" for n in args.records]
    rows, skipped = {}, {}
    for path in paths:
        record = json.loads(path.read_text())
        if "episodes_rows" not in record:
            continue
        run = ROOT / record["run"]
        if not (run / "config.yaml").is_file():
            skipped[path.stem] = record["run"]
            print(f"{path.stem}: its run {record['run']!r} is not here, skipped", flush=True)
            continue
        theirs = [r["opensim"]["walked"] for r in record["episodes_rows"]]
        base = load_policy(run, seed=record.get("seed", 0), checkpoint=record.get("checkpoint"))
        row = {"run": record["run"], "opensim_walked": theirs}
        for name, overrides in variants.items():
            here = outcomes_here(with_env_overrides(base, overrides), len(theirs), record["seconds"])
            here["agree_with_opensim"] = sum(a == b for a, b in zip(here["walked"], theirs, strict=True))
            row[name] = here
            print(f"{path.stem} ({name}): walk {sum(here['walked'])} of {len(theirs)} here, {sum(theirs)} in OpenSim; "
                  f"{here['agree_with_opensim']} episodes' outcomes agree", flush=True)  # fmt: skip
        rows[path.stem] = row
    totals = {name: {"agree": sum(r[name]["agree_with_opensim"] for r in rows.values()),
                     "walked_here": sum(sum(r[name]["walked"]) for r in rows.values()),
                     "walked_opensim": sum(sum(r["opensim_walked"]) for r in rows.values()),
                     "episodes": sum(len(r["opensim_walked"]) for r in rows.values())}
              for name in variants}  # fmt: skip
    for name, t in totals.items():
        print(f"{name}: {t['agree']} of {t['episodes']} episodes agree with OpenSim "
              f"(walk {t['walked_here']} here, {t['walked_opensim']} there)")  # fmt: skip
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.json, {"variants": variants, "totals": totals, "records": rows, "skipped": skipped})
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
