"""atsd3-jax: AT_SD3 gait adjustment on a batched MJX musculoskeletal leg."""

__version__ = "0.1.0"
