"""MJX environments of atsd3-jax: the L2M2019 22-muscle leg model and its physics."""

from envs.leg_model import COORDINATES, MUSCLES, coordinates_to_qpos, load_mj_model

__all__ = ["COORDINATES", "MUSCLES", "coordinates_to_qpos", "load_mj_model"]
