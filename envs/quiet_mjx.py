"""Silence the two lines mujoco-mjx's optional Warp backend prints when Warp is not installed
("Failed to import warp: ...", "Failed to import mujoco_warp: ..."): this project runs MJX's JAX
implementation only. ``install()`` puts an import hook in front of ``mujoco.mjx.warp`` (whoever
imports MJX first: the env, brax, a user's notebook), so nothing is imported early; anything else
printed while that module loads passes through unchanged, and errors propagate as before."""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import io
import sys

WARP_MODULE = "mujoco.mjx.warp"
WARP_MESSAGES = ("Failed to import warp:", "Failed to import mujoco_warp:")


class _QuietLoader(importlib.abc.Loader):
    def __init__(self, loader: importlib.abc.Loader):
        self.loader = loader

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module) -> None:
        captured = io.StringIO()
        try:
            with contextlib.redirect_stdout(captured):
                self.loader.exec_module(module)
        finally:
            for line in captured.getvalue().splitlines(keepends=True):
                if not line.startswith(WARP_MESSAGES):
                    sys.stdout.write(line)


class _QuietWarpFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != WARP_MODULE:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path, target)
        if spec is not None and spec.loader is not None:
            spec.loader = _QuietLoader(spec.loader)
        return spec


def install() -> None:
    """Add the hook once (a no-op if MJX's Warp module was imported already)."""
    if WARP_MODULE not in sys.modules and not any(isinstance(f, _QuietWarpFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _QuietWarpFinder())
