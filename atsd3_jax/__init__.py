"""atsd3-jax: AT_SD3 gait adjustment on a batched MJX musculoskeletal leg.

``load_config``, ``load_policy``, ``evaluate_run`` and ``softmax_operator`` load lazily, so
``import atsd3_jax`` (and the ``atsd3`` command line's help and config checks) imports neither JAX
nor MuJoCo until it is needed (``atsd3 render`` picks MuJoCo's GL backend first).
"""

from __future__ import annotations

from typing import Any

import envs  # noqa: F401  (light; installs envs.quiet_mjx's hook before brax or an env imports MJX)
from atsd3_jax._moved import install as _install_moved_modules

__version__ = "0.1.0"
__all__ = ["evaluate_run", "load_config", "load_policy", "softmax_operator"]

_install_moved_modules()


def load_policy(run_dir, seed: int = 0, checkpoint: int | None = None):
    """The trained deterministic policy of a run directory (``atsd3_jax.training.run.load_policy``)."""
    from atsd3_jax.training.run import load_policy as load

    return load(run_dir, seed, checkpoint)


def __getattr__(name: str) -> Any:
    if name == "load_config":
        from atsd3_jax.config import load_config

        return load_config
    if name == "softmax_operator":
        from atsd3_jax.agents.sd3.softmax import softmax_operator

        return softmax_operator
    if name == "evaluate_run":
        from atsd3_jax.analysis.evaluation import evaluate_run

        return evaluate_run
    raise AttributeError(f"module 'atsd3_jax' has no attribute {name!r}")
