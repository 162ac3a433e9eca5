"""The exceptions of the simulator package: one base, one parameter error.

Each class also derives from the builtin it always was (``ValueError`` for a
bad value, ``RuntimeError`` for a failure), so ``except ValueError`` keeps
catching what it caught.
"""

from __future__ import annotations


class ImpedanceControllerError(Exception):
    """Base of every error raised by ``ros_impedance_controller``."""


class ParameterError(ImpedanceControllerError, ValueError):
    """A parameter value refused; the message names it.

    The error of the one parameter parser (``parameter_parsing``): the
    simulator node, the video recorder, the UR driver emulation and the web
    viewer node raise it; the lab's ``ConfigError`` is one.
    """
