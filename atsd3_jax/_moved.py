"""The flat module paths of atsd3-jax 0.1 (``atsd3_jax.train``, ``atsd3_jax.evaluation``, ...) as
aliases of the modules' homes in ``agents/``, ``training/`` and ``analysis/``, kept for one release:
``import atsd3_jax.gait`` gives the module object of ``atsd3_jax.analysis.gait`` itself."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

MOVED = {
    "networks": "agents.sd3.networks",
    "losses": "agents.sd3.losses",
    "learner": "agents.sd3.learner",
    "train": "agents.sd3.train",
    "replay_buffer": "agents.sd3.replay_buffer",
    "param_noise": "agents.sd3.param_noise",
    "attention": "agents.sd3.attention",
    "representation": "agents.sd3.representation",
    "softmax": "agents.sd3.softmax",
    "ppo": "agents.ppo.train",
    "es": "agents.cmaes.es",
    "reflex": "agents.reflex",
    "residual": "agents.residual",
    "controller": "agents.controller",
    "policy": "agents.policy",
    "run": "training.run",
    "run_dir": "training.run_dir",
    "checkpoint": "training.checkpoint",
    "watchdog": "training.watchdog",
    "program_cache": "training.program_cache",
    "sharding": "training.sharding",
    "runtime": "training.runtime",
    "evaluation": "analysis.evaluation",
    "gait": "analysis.gait",
    "figures": "analysis.figures",
    "compare": "analysis.compare",
    "report": "analysis.report",
    "render": "analysis.render",
}  # old name under atsd3_jax -> its module under atsd3_jax


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path, target=None):
        package, _, name = fullname.partition(".")
        if package == "atsd3_jax" and name in MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        return importlib.import_module("atsd3_jax." + MOVED[spec.name.partition(".")[2]])

    def exec_module(self, module) -> None:
        pass  # the module it aliases is already executed


def install() -> None:
    """Add the finder of the old paths (once per process)."""
    if not any(isinstance(finder, _MovedModuleFinder) for finder in sys.meta_path):
        sys.meta_path.append(_MovedModuleFinder())
