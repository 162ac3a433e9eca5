"""The exception base of the web viewer and its console.

Each error also derives from the builtin it always was (``ValueError``,
``RuntimeError``, ``PermissionError``), so ``except ValueError`` keeps
catching what it caught.
"""

from __future__ import annotations


class WebViewerError(Exception):
    """Base of every error raised by ``viewer``."""
