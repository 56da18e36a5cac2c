"""Data-parallel placement over the local devices with ``jax.sharding`` (JAX's SPMD partitioner).

One mesh axis, ``"data"``. The env batch and the replay buffer are split over it along their batch
/ capacity axes (after the seed axis), minibatches are constrained to it inside the update, and
parameters and optimiser states are replicated, so XLA computes per-device gradients and
all-reduces them: the same program on 1 CPU, 2 host devices or 8 GPUs.
"""

from __future__ import annotations

import jax
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def make_mesh(num_devices: int = 0) -> Mesh:
    """A 1-D mesh over the first ``num_devices`` local devices (0: all of them)."""
    devices = jax.local_devices()
    if num_devices > len(devices):
        raise ValueError(f"train.num_devices={num_devices} but only {len(devices)} local devices are available")
    return Mesh(devices[: num_devices or len(devices)], ("data",))


def check_divisible(mesh: Mesh, **sizes: int) -> None:
    for name, size in sizes.items():
        if size % mesh.size:
            raise ValueError(
                f"{name}={size} must be divisible by the number of devices ({mesh.size}) to shard over them"
            )


def replicated(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, PartitionSpec())


def split_axis(mesh: Mesh, axis: int, ndim: int) -> NamedSharding:
    """Split dimension ``axis`` of an ``ndim``-array over the mesh (replicated if it has no such axis)."""
    if ndim <= axis:
        return replicated(mesh)
    return NamedSharding(mesh, PartitionSpec(*([None] * axis), "data"))
