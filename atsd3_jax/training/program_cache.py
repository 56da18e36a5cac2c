"""Traced programs kept across processes with ``jax.export``: a warm start without tracing.

JAX's persistent compilation cache saves the XLA compile, but each new process still traces and
lowers its programs in Python, and for the training chunk (an MJX leg with 10 physics steps per env
step inside the scan) that was most of a warm start. ``ProgramCache.jit`` exports a jitted function
once (its StableHLO, with the input and output trees), keeps it under ``<cache>/programs/``, and a
later process deserializes it and compiles it (an XLA compile the compilation cache answers)
instead of tracing it again.

An entry's key is the SHA-256 of: the program's name, the caller's key parts (the config as JSON),
``code_version()`` (the bytes of every source, model and data file of ``atsd3_jax`` and ``envs``),
the jax and jaxlib versions, the backend, its device count and ``jax_enable_x64``, and the
arguments' tree, shapes and dtypes. Anything that changes the program changes the key, so a stale
or foreign entry is never read; an entry whose bytes do not hash to its recorded digest is
discarded and traced again. Multi-device (sharded) programs are not exported: they trace as usual.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pickle
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax

ROOT = Path(__file__).resolve().parents[1]
_SOURCE_DIRS = ("atsd3_jax", "envs")
_SOURCE_SUFFIXES = (".py", ".xml", ".txt", ".csv", ".json", ".stl", ".obj")
FORMAT = 1  # the entry layout below


@functools.cache
def code_version() -> str:
    """SHA-256 over the relative paths and bytes of the package's source, model and data files."""
    digest = hashlib.sha256()
    for top in _SOURCE_DIRS:
        for path in sorted((ROOT / top).rglob("*")):
            if path.is_file() and path.suffix in _SOURCE_SUFFIXES and "__pycache__" not in path.parts:
                digest.update(str(path.relative_to(ROOT)).encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()


def file_digest(path: str | Path) -> str | None:
    """SHA-256 of a file a config names (a parameter file outside the package), None if absent."""
    path = Path(path)
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


# train.* keys that only the host's run loop reads (how long to run, the wheels' schedule), never a traced
# program: a resume that extends a run (``--resume RUN train.total_env_steps=...``) loads the run's programs,
# not traces them
HOST_LOOP_KEYS = ("total_env_steps", "time_budget_s", "assist_anneal_transitions")


def config_key(config) -> dict[str, Any]:
    """What of a run's config a program depends on: the whole config but ``HOST_LOOP_KEYS``, and the
    bytes of the reflex parameter files it names (they may lie outside the package, so
    ``code_version`` misses them)."""
    from atsd3_jax import config as config_lib

    files = {name: file_digest(config_lib.shipped_params_path(name))
             for name in (config.agent.base_params, config.es.init_params)}  # fmt: skip
    values = config_lib.to_dict(config)
    values["train"] = {k: v for k, v in values["train"].items() if k not in HOST_LOOP_KEYS}
    return {"config": values, "files": files}


def _spec(tree: Any) -> Any:
    def one(x):
        x = x if hasattr(x, "shape") and hasattr(x, "dtype") else jax.numpy.asarray(x)
        return jax.ShapeDtypeStruct(x.shape, x.dtype)

    return jax.tree.map(one, tree)


def _platform_key() -> dict[str, Any]:
    import jaxlib

    devices = jax.devices()
    return {
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "backend": jax.default_backend(),
        "device_kind": devices[0].device_kind,
        "devices": len(devices),
        "x64": bool(jax.config.jax_enable_x64),
    }


class CachedProgram:
    """A compiled program with pytree arguments and results, from an export (cached or fresh)."""

    def __init__(self, exported, in_tree, out_tree, donate_argnums: Sequence[int], source: str):
        self.exported, self.in_tree, self.out_tree = exported, in_tree, out_tree
        self.source = source  # "cache" or "traced"
        out_avals = [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in exported.out_avals]
        self.out_spec = jax.tree.unflatten(out_tree, out_avals)  # known without compiling
        numbered = jax.tree.unflatten(in_tree, list(range(in_tree.num_leaves)))
        self._donated = tuple(sorted(i for a in donate_argnums for i in jax.tree.leaves(numbered[a])))
        self._compiled = None
        self.executable = None

    def compiled(self) -> Callable[..., Any]:
        """The XLA executable (compiled on first use; the compilation cache answers a warm start),
        called with the program's pytree arguments."""
        if self._compiled is None:
            avals = [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in self.exported.in_avals]
            executable = jax.jit(self.exported.call, donate_argnums=self._donated).lower(*avals).compile()
            self.executable = executable  # jax's Compiled: ``as_text()`` is the optimised HLO

            def call(*args):
                leaves, tree = jax.tree.flatten(args)
                if tree != self.in_tree:
                    raise TypeError(f"arguments of another structure than the program's: {tree} vs {self.in_tree}")
                return jax.tree.unflatten(self.out_tree, executable(*leaves))

            self._compiled = call
        return self._compiled

    def __call__(self, *args):
        return self.compiled()(*args)


class ProgramCache:
    """Exported programs in ``directory`` (None: no cache, every program is traced)."""

    def __init__(self, directory: str | Path | None):
        self.directory = Path(directory) if directory is not None else None

    def key(self, name: str, key_parts: Any, example_args: tuple) -> str:
        leaves, tree = jax.tree.flatten(example_args)
        record = {
            "format": FORMAT,
            "name": name,
            "parts": key_parts,
            "code": code_version(),
            "platform": _platform_key(),
            # object addresses in static fields' reprs (MJX's hash wrappers of NumPy arrays) vary by process
            "tree": re.sub(r" at 0x[0-9a-fA-F]+", "", str(tree)),
            "avals": [[list(x.shape), str(x.dtype)] for x in leaves],
        }
        return hashlib.sha256(json.dumps(record, sort_keys=True, default=str).encode()).hexdigest()

    def jit(
        self,
        name: str,
        fn: Callable[..., Any],
        example_args: tuple,
        key_parts: Any,
        donate_argnums: Sequence[int] = (),
        log: Callable[[str], None] | None = None,
    ) -> CachedProgram:
        """``fn`` compiled for arguments shaped like ``example_args`` (arrays or ShapeDtypeStructs),
        loaded from the cache when an entry with the same key exists, else traced, exported and
        stored."""
        example = _spec(example_args)
        in_leaves, in_tree = jax.tree.flatten(example)
        path = key = None
        if self.directory is not None:
            key = self.key(name, key_parts, example)
            path = self.directory / f"{name}-{key[:32]}.jaxprog"
            loaded = _load(path, key)
            if loaded is not None:
                exported, out_tree = loaded
                return CachedProgram(exported, in_tree, out_tree, donate_argnums, "cache")
        out_trees = []

        def flat_fn(*leaves):
            out = fn(*jax.tree.unflatten(in_tree, list(leaves)))
            out_leaves, out_tree = jax.tree.flatten(out)
            out_trees.append(out_tree)
            return out_leaves

        exported = jax.export.export(jax.jit(flat_fn))(*in_leaves)
        if path is not None:
            _store(path, key, exported, out_trees[-1])
            if log is not None:
                log(f"program {name} traced and stored in the program cache")
        return CachedProgram(exported, in_tree, out_trees[-1], donate_argnums, "traced")


def _load(path: Path, key: str):
    """(exported, out_tree) of the entry for ``key``, or None if it is absent, damaged or holds
    another key (then it is removed)."""
    try:
        blob = path.read_bytes()
    except OSError:
        return None
    try:
        header, body = blob.split(b"\n", 1)
        meta = json.loads(header)
        intact = hashlib.sha256(body).hexdigest() == meta["sha256"]
        if meta.get("format") != FORMAT or meta.get("key") != key or not intact:
            raise ValueError("another key, or a digest mismatch")
        exported_bytes, tree_bytes = body[: meta["exported_size"]], body[meta["exported_size"] :]
        return jax.export.deserialize(bytearray(exported_bytes)), pickle.loads(tree_bytes)
    except Exception:  # a damaged or foreign entry: trace again and replace it
        path.unlink(missing_ok=True)
        return None


def _store(path: Path, key: str, exported, out_tree) -> None:
    exported_bytes = bytes(exported.serialize())
    body = exported_bytes + pickle.dumps(out_tree)
    meta = {"format": FORMAT, "key": key, "sha256": hashlib.sha256(body).hexdigest(),
            "exported_size": len(exported_bytes)}  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(json.dumps(meta).encode() + b"\n" + body)
    tmp.replace(path)  # atomic: a concurrent reader sees the old entry or the new one
