"""The exception hierarchy of robin_pin: catch :class:`RobinError` for all of them."""


class RobinError(Exception):
    """Root of every error raised by robin_pin."""


class ParameterError(RobinError, ValueError):
    """A model, controller or obstacle parameter is unknown, of the wrong type or out of range."""


class ConfigurationError(RobinError, ValueError):
    """A joint configuration, velocity or command has the wrong size or a non-finite entry."""


class FrameError(RobinError, KeyError):
    """A frame name that the model does not have."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


class SingularityError(RobinError, ArithmeticError):
    """A quantity is undefined at this pose, e.g. the developed view of a point on the pipe axis."""


class ScenarioError(RobinError, ValueError):
    """A scenario file is missing, malformed or inconsistent."""


class OutputError(RobinError, OSError):
    """A result cannot be written: the path is not writable, a directory, a symlink, or
    holds earlier results (pass ``force``)."""


class CoreError(RobinError, ImportError):
    """robin_pin's compiled core is missing or was built for another pin release."""
