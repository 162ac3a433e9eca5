"""The exception base of ``topic_plot`` and the ``plot_topics`` tool."""

from __future__ import annotations


class TopicPlotError(Exception):
    """Base of every error raised by ``topic_plot`` and ``plot_topics``."""
