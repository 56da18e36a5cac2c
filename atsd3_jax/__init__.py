"""atsd3-jax: AT_SD3 gait adjustment on a batched MJX musculoskeletal leg."""

from atsd3_jax.config import load_config
from atsd3_jax.softmax_operator import softmax_operator

__version__ = "0.1.0"
__all__ = ["load_config", "load_policy", "softmax_operator"]


def load_policy(run_dir, seed: int = 0, checkpoint: int | None = None):
    """The trained deterministic policy of a run directory (``atsd3_jax.run.load_policy``)."""
    from atsd3_jax.run import load_policy as load

    return load(run_dir, seed, checkpoint)
