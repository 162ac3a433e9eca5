"""The exception base of ``base_controllers`` (controller, transports, components, utilities).

Each error also derives from the builtin it always was (``ValueError``,
``RuntimeError``), so ``except ValueError`` keeps catching what it caught.
"""

from __future__ import annotations


class BaseControllersError(Exception):
    """Base of every error raised by ``base_controllers``."""
