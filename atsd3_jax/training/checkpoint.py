"""Checkpoints of a run: orbax's ``CheckpointManager`` over named items, with errors that say what
is wrong instead of a traceback from inside orbax.

A checkpoint is one step directory (the chunk index) under ``<run>/checkpoints`` holding
pytree items (the training state, optionally the replay buffer, ...) and a JSON ``meta`` item
(position, config, which items are present and the key paths of their leaves). Each pytree is
stored as a flat mapping ``leaf_00000, leaf_00001, ...`` of its non-empty leaves (orbax refuses
zero-size arrays, which MJX's ``Data`` has); restoring rebuilds the tree from the abstract target
and checks that the key paths match. orbax writes each step into a temporary
directory and renames it when complete, so a process killed mid-save leaves the earlier
checkpoints intact; only the last ``keep`` are kept.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from atsd3_jax.errors import CheckpointError


class Checkpoints:
    """The checkpoints of one run directory."""

    def __init__(self, directory: str | Path, keep: int = 2, *, create: bool = True):
        self.directory = Path(directory).absolute()
        if not create and not self.directory.is_dir():
            raise CheckpointError(f"no checkpoints in {str(directory)!r} (the directory does not exist)")
        options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=create, enable_async_checkpointing=False)
        self._manager = ocp.CheckpointManager(self.directory, options=options)

    def steps(self) -> list[int]:
        """Complete checkpoints, oldest first."""
        self._manager.reload()
        return sorted(self._manager.all_steps())

    def latest(self) -> int | None:
        steps = self.steps()
        return steps[-1] if steps else None

    def save(self, step: int, items: dict[str, Any], meta: dict[str, Any]) -> Path:
        """Write ``items`` (pytrees of arrays, ``None`` ones skipped) and ``meta`` as checkpoint ``step``."""
        present = {k: v for k, v in items.items() if v is not None}
        args = {k: ocp.args.StandardSave(_flat(v)) for k, v in present.items()}
        meta = {**meta, "items": sorted(present), "layout": {k: leaf_paths(v) for k, v in present.items()}}
        self._manager.save(step, args=ocp.args.Composite(meta=ocp.args.JsonSave(meta), **args), force=True)
        self._manager.wait_until_finished()
        return self.directory / str(step)

    def meta(self, step: int) -> dict[str, Any]:
        """The JSON ``meta`` item of checkpoint ``step``."""
        path = self.directory / str(step) / "meta" / "metadata"
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise CheckpointError(
                f"checkpoint {self._where(step)} is unreadable: its meta item ({path.name}) could not be read "
                f"({type(error).__name__}: {error}).{self._hint(step)}"
            ) from None

    def restore(self, step: int, targets: dict[str, Any],
                fillable: Callable[[str], bool] | None = None) -> dict[str, Any]:  # fmt: skip
        """The items named in ``targets`` of checkpoint ``step``; targets are abstract pytrees
        (``jax.ShapeDtypeStruct`` leaves with shardings). Target leaves that the checkpoint lacks
        are zeros where ``fillable(key path)`` allows it (values the next step overwrites, such as
        an env's per-step metrics added by a later version); any other difference is an error."""
        meta = self.meta(step)
        missing = sorted(set(targets) - set(meta.get("items", [])))
        if missing:
            raise CheckpointError(f"checkpoint {self._where(step)} has no {', '.join(missing)} item")
        stored = {}  # per item: target leaf index -> the checkpoint's leaf index, None where zero-filled
        for name, target in targets.items():
            stored[name] = _match_layout(meta.get("layout", {}).get(name), leaf_paths(target), fillable)
            if stored[name] is None:
                raise CheckpointError(
                    f"checkpoint {self._where(step)}: item {name!r} has another structure than this config's "
                    "(written by another version or config)"
                )
        args = {k: ocp.args.StandardRestore(_flat(v, stored[k])) for k, v in targets.items()}
        try:
            restored = self._manager.restore(step, args=ocp.args.Composite(**args))
        except Exception as error:  # orbax raises many kinds (ValueError, FileNotFoundError, tensorstore errors)
            raise CheckpointError(
                f"checkpoint {self._where(step)} could not be restored ({_first_line(error)}). "
                f"It is corrupt, or it was written for different shapes.{self._hint(step)}"
            ) from None
        out = {k: _unflat(targets[k], restored[k], stored[k]) for k in targets}
        for name, target in targets.items():
            want = [(x.shape, x.dtype) for x in jax.tree.leaves(target)]
            got = [(x.shape, x.dtype) for x in jax.tree.leaves(out[name])]
            if want != got:
                raise CheckpointError(f"checkpoint {self._where(step)}: item {name!r} has other shapes than expected")
        return out

    def read_leaves(self, step: int, item: str, paths: list[str]) -> list[np.ndarray | None]:
        """The leaves at key paths ``paths`` of item ``item`` of checkpoint ``step`` as saved (shape
        and dtype), read alone (orbax's partial restore: a policy's parameters without the
        optimiser states, the env states or the replay buffer); None for an empty leaf."""
        meta = self.meta(step)
        layout = meta.get("layout", {}).get(item)
        if item not in meta.get("items", []) or layout is None:
            raise CheckpointError(f"checkpoint {self._where(step)} has no {item} item with a layout")
        index = {path: i for i, path in enumerate(layout)}
        lacking = [path for path in paths if path not in index]
        if lacking:
            raise CheckpointError(
                f"checkpoint {self._where(step)}: item {item!r} has no {lacking[0]} "
                "(written by another version or config)"
            )
        directory = self.directory / str(step) / item
        try:
            checkpointer = ocp.PyTreeCheckpointer()
            saved = checkpointer.metadata(directory).item_metadata.tree
            names = [f"leaf_{index[path]:05d}" for path in paths]
            present = [name for name in names if name in saved]
            target = {name: jax.ShapeDtypeStruct(saved[name].shape, saved[name].dtype) for name in present}
            restore_args = {name: ocp.RestoreArgs(restore_type=np.ndarray) for name in present}
            restored = checkpointer.restore(
                directory, args=ocp.args.PyTreeRestore(target, restore_args=restore_args, partial_restore=True)
            )
        except Exception as error:  # orbax raises many kinds (ValueError, FileNotFoundError, tensorstore errors)
            raise CheckpointError(
                f"checkpoint {self._where(step)} could not be read ({_first_line(error)}).{self._hint(step)}"
            ) from None
        return [np.asarray(restored[name]) if name in restored else None for name in names]

    def close(self) -> None:
        self._manager.close()

    def _where(self, step: int) -> str:
        return repr(str(self.directory / str(step)))

    def _hint(self, step: int) -> str:
        earlier = [s for s in self.steps() if s < step]
        if not earlier:
            return ""
        return f" Move it away to resume from the one before (chunk {earlier[-1]})."


def _first_line(error: Exception) -> str:
    """``Type: the first line of the message`` (orbax's messages run to pages)."""
    text = str(error).strip()
    return f"{type(error).__name__}: {text.splitlines()[0][:300] if text else ''}"


def abstract_like(tree: Any, shardings: Any) -> Any:
    """``jax.ShapeDtypeStruct`` leaves (shape, dtype of ``tree``, placement from ``shardings``)."""
    return jax.tree.map(lambda x, s: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=s), tree, shardings)


def leaf_paths(tree: Any) -> list[str]:
    """The key path of every leaf (empty ones included), as text."""
    return [jax.tree_util.keystr(path) for path, _ in jax.tree_util.tree_flatten_with_path(tree)[0]]


def _match_layout(stored: list[str] | None, wanted: list[str],
                  fillable: Callable[[str], bool] | None) -> list[int | None] | None:  # fmt: skip
    """For each wanted key path, the index of the stored leaf with that path (None: fill with zeros),
    or None when the layouts differ in a way that ``fillable`` does not allow."""
    if stored is None:
        return None
    if stored == wanted:
        return list(range(len(wanted)))
    index = {path: i for i, path in enumerate(stored)}
    lacking = [path for path in wanted if path not in index]
    if set(stored) - set(wanted) or not all(fillable and fillable(p) for p in lacking):
        return None
    return [index.get(path) for path in wanted]


def _flat(tree: Any, stored: list[int | None] | None = None) -> dict[str, Any]:
    """``{leaf_00000: leaf, ...}`` of the leaves with at least one element, numbered by ``stored``
    (each leaf's index in the checkpoint, None for leaves it lacks) or in order."""
    leaves = jax.tree.leaves(tree)
    stored = list(range(len(leaves))) if stored is None else stored
    return {f"leaf_{j:05d}": x for x, j in zip(leaves, stored, strict=True) if j is not None and x.size > 0}


def _unflat(target: Any, flat: dict[str, Any], stored: list[int | None] | None = None) -> Any:
    """``target``'s tree with the restored leaves; zero-size leaves, and those the checkpoint
    lacks (``stored``), are created as zeros, placed as the target says."""
    leaves, treedef = jax.tree.flatten(target)
    stored = list(range(len(leaves))) if stored is None else stored

    def leaf(i, x):
        if x.size > 0 and stored[i] is not None:
            return flat[f"leaf_{stored[i]:05d}"]
        sharding = getattr(x, "sharding", None)
        return (
            jax.device_put(jax.numpy.zeros(x.shape, x.dtype), sharding)
            if sharding
            else jax.numpy.zeros(x.shape, x.dtype)
        )

    return jax.tree.unflatten(treedef, [leaf(i, x) for i, x in enumerate(leaves)])
