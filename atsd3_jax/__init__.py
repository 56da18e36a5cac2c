"""atsd3-jax: AT_SD3 gait adjustment on a batched MJX musculoskeletal leg."""

from atsd3_jax.config import load_config
from atsd3_jax.softmax_operator import softmax_operator

__version__ = "0.1.0"
__all__ = ["load_config", "softmax_operator"]
