"""A run directory on disk and what reads it without JAX: the files (``RunDir``), the signals
that stop a run (``StopRequest``), the checkpoint's config check and ``resume_config``. Every
algorithm's trainer (``atsd3_jax.agents``) builds on this module through ``atsd3_jax.training``,
and the command line checks a ``--resume`` here before JAX starts.
"""

from __future__ import annotations

import contextlib
import gzip
import json
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import yaml

from atsd3_jax import config as config_lib
from atsd3_jax.config import Config
from atsd3_jax.errors import CheckpointError, RunError

CHECKPOINT_FORMAT = 1


class RunDir:
    """The files of one run."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.config_yaml = self.path / "config.yaml"
        self.config_json = self.path / "config.json"
        self.metrics = self.path / "metrics.jsonl"
        self.console = self.path / "console.log"
        self.checkpoint_dir = self.path / "checkpoints"
        self.tensorboard_dir = self.path / "tensorboard"
        self._writer = None

    # ----- creation and config -----------------------------------------------------------------
    @classmethod
    def create(cls, path: str | Path, config: Config) -> RunDir:
        """A new run directory; refuses one that already holds files (nothing is overwritten)."""
        run = cls(path)
        if run.path.exists() and (not run.path.is_dir() or any(run.path.iterdir())):
            raise RunError(
                f"run directory {str(run.path)!r} already exists and is not empty: "
                f"continue it with `atsd3 train --resume {run.path}` or choose another --run-dir"
            )
        run.path.mkdir(parents=True, exist_ok=True)
        run.write_config(config)
        return run

    @classmethod
    def open(cls, path: str | Path) -> RunDir:
        run = cls(path)
        if not run.config_yaml.is_file():
            raise RunError(f"{str(run.path)!r} is not a run directory (no config.yaml in it)")
        return run

    def read_config(self) -> Config:
        try:
            values = yaml.safe_load(self.config_yaml.read_text())
            return config_lib.from_dict(values)
        except (KeyError, TypeError, ValueError, yaml.YAMLError) as error:
            raise RunError(f"{str(self.config_yaml)!r} does not hold a valid config: {error}") from None

    def write_config(self, config: Config) -> None:
        values = config_lib.to_dict(config)
        _write_atomic(self.config_yaml, yaml.safe_dump(values, sort_keys=False))
        _write_atomic(self.config_json, json.dumps(values, indent=1) + "\n")

    # ----- logs --------------------------------------------------------------------------------
    def log(self, message: str) -> None:
        """Print to stderr and append to console.log."""
        print(message, file=sys.stderr, flush=True)
        with self.console.open("a") as f:
            f.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')}  {message}\n")

    def append_metrics(self, record: dict[str, Any], use_tensorboard: bool = False) -> None:
        with self.metrics.open("a") as f:
            f.write(json.dumps(record, allow_nan=True) + "\n")
        if use_tensorboard:
            if self._writer is None:
                from tensorboardX import SummaryWriter

                self._writer = SummaryWriter(str(self.tensorboard_dir))
            for key, value in record.items():
                if isinstance(value, int | float) and key != "env_steps":
                    self._writer.add_scalar(key, value, record["env_steps"])
            self._writer.flush()

    def read_console(self) -> str:
        """console.log's text, or a shipped record's ``console.log.gz``'s ("" where neither is)."""
        packed = self.console.with_name(self.console.name + ".gz")
        if self.console.is_file():
            return self.console.read_text()
        return gzip.decompress(packed.read_bytes()).decode() if packed.is_file() else ""

    def read_metrics(self) -> list[dict[str, Any]]:
        """The records of metrics.jsonl, or of a shipped record's ``metrics.jsonl.gz`` (a line cut
        short by a kill is skipped)."""
        packed = self.metrics.with_name(self.metrics.name + ".gz")
        if self.metrics.is_file():
            text = self.metrics.read_text()
        elif packed.is_file():
            text = gzip.decompress(packed.read_bytes()).decode()
        else:
            return []
        out = []
        for line in text.splitlines():
            with contextlib.suppress(ValueError):
                out.append(json.loads(line))
        return out

    def unpack(self) -> None:
        """Undo a shipped record's packing of the files a run appends to (``metrics.jsonl.gz``,
        ``console.log.gz``; benchmarks/ship_record.py), so that a resumed CMA-ES record goes on
        writing them whole."""
        for plain in (self.metrics, self.console):
            packed = plain.with_name(plain.name + ".gz")
            if packed.is_file() and not plain.is_file():
                _write_atomic(plain, gzip.decompress(packed.read_bytes()).decode())
                packed.unlink()

    def rewind_metrics(self, chunk: int) -> int:
        """Keep the records up to ``chunk`` (the checkpoint resumed from); the later ones, from work
        lost with the process, move to metrics.rewound.jsonl. Returns how many moved."""
        if not self.metrics.is_file():
            return 0
        keep, moved = [], []
        for line in self.metrics.read_text().splitlines():
            try:
                record = json.loads(line)
                (keep if record.get("chunk", 0) <= chunk else moved).append(line)
            except ValueError:
                moved.append(line)
        if moved:
            with (self.path / "metrics.rewound.jsonl").open("a") as f:
                f.write("\n".join(moved) + "\n")
            _write_atomic(self.metrics, "".join(line + "\n" for line in keep))
        return len(moved)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


class StopRequest:
    """SIGINT / SIGTERM set ``signal_name``; the loop checks it after each chunk. A second SIGINT
    raises KeyboardInterrupt at once."""

    def __init__(self, log: Callable[[str], None]):
        self.signal_name: str | None = None
        self._log = log

    def _handle(self, signum, frame):
        name = signal.Signals(signum).name
        if self.signal_name is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signal_name = name
        self._log(
            f"{name}: finishing the chunk in flight, then saving a checkpoint and stopping"
            + (" (Ctrl-C again aborts without saving)" if signum == signal.SIGINT else "")
        )

    @contextlib.contextmanager
    def installed(self) -> Iterator[StopRequest]:
        previous = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)

    @property
    def exit_code(self) -> int:
        """128 + the signal's number, as shells report a process ended by it."""
        return 128 + int(signal.Signals[self.signal_name]) if self.signal_name else 0


def check_same_config(checkpoints, step: int, meta: dict[str, Any], config: Config) -> None:
    """Refuse a checkpoint that atsd3-jax did not write, or that belongs to another config
    (``config.RESUME_KEYS`` may differ)."""
    where = str(checkpoints.directory / str(step))
    if meta.get("format") != CHECKPOINT_FORMAT or "config" not in meta:
        raise CheckpointError(f"checkpoint {where!r} was not written by atsd3-jax")
    try:
        saved = config_lib.from_dict(meta["config"])
    except (KeyError, TypeError, ValueError) as error:
        raise CheckpointError(f"checkpoint {where!r} holds an unusable config: {error}") from None
    changed = {k: v for k, v in config_lib.differences(saved, config).items() if k not in config_lib.RESUME_KEYS}
    if changed:
        listed = "; ".join(f"{k}: {a!r} in the checkpoint, {b!r} here" for k, (a, b) in list(changed.items())[:6])
        raise CheckpointError(f"checkpoint {where!r} belongs to another config ({listed})")


def resume_config(run_dir: str | Path, overrides: dict[str, Any] | None = None) -> Config:
    """The saved config of a run with the allowed ``overrides`` (``config.RESUME_KEYS``) applied."""
    run = RunDir.open(run_dir)
    refused = sorted(k for k in (overrides or {}) if k not in config_lib.RESUME_KEYS)
    if refused:
        raise RunError(
            f"--resume keeps the run's config; {', '.join(refused)} cannot change "
            f"(allowed: {', '.join(config_lib.RESUME_KEYS)})"
        )
    return config_lib.make_config(overrides, base=run.read_config())
