"""The errors the command line reports in one line (exit code 2), importable without JAX."""


class RunError(RuntimeError):
    """A run directory that cannot be used as asked (exists already, missing, refused override)."""


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable or from another config."""


class EvaluationError(Exception):
    """The run cannot be evaluated as asked (wrong env, bad sizes)."""


class RenderError(RuntimeError):
    """No OpenGL backend, or the renderer failed."""
