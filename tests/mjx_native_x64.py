"""Run by tests/test_mjx_native.py in a fresh process with JAX_ENABLE_X64=1: MJX vs native, float64.

Usage: ``mjx_native_x64.py N_CONTROL_STEPS PATTERN``, PATTERN "random" (uniform random
excitations) or an OpenSim replay pattern. Prints one JSON line: the max |qpos difference| after
each control step from the reset pose.
"""

import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.training.runtime import enable_compilation_cache
from envs import coordinates_to_qpos, load_mj_model
from envs.physics import LegPhysics, NativeLegPhysics


def main(n_control: int, pattern: str) -> None:
    assert jax.config.read("jax_enable_x64"), "run with JAX_ENABLE_X64=1"
    enable_compilation_cache()
    m = load_mj_model()
    q0 = coordinates_to_qpos(m, {})
    rng = np.random.default_rng(0)
    if pattern == "random":
        excitations = rng.uniform(0.0, 1.0, size=(n_control, m.nu))
    else:
        from envs.model.fidelity import action_to_excitation_index, load_rollouts

        r = next(r for r in load_rollouts()["rollouts"] if r["pattern"] == pattern)
        excitations = np.asarray(r["actions"])[:n_control][:, action_to_excitation_index(m)]
    native = NativeLegPhysics(m)
    native.reset(q0)
    ref = []
    for e in excitations:
        native.step(e, 10)
        ref.append(native.data.qpos.copy())
    physics = LegPhysics(m)
    state = jax.jit(physics.init)(q0)

    def body(s, e):
        s = physics.step(s, e, 10)
        return s, s.data.qpos

    _, qpos = jax.jit(lambda s, e: jax.lax.scan(body, s, e))(state, jnp.asarray(excitations))
    diff = np.abs(np.asarray(qpos) - np.array(ref)).max(axis=1)
    print(json.dumps({"dtype": str(qpos.dtype), "max_abs_qpos_diff_per_step": diff.tolist(),
                      "pelvis_height_end": float(ref[-1][1])}))  # fmt: skip


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
