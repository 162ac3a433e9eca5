"""pytest configuration shared by every test folder.

Unit tests (``tests/unit``) need no ROS master. rostest suites (``*.test``
anywhere under ``tests/``) are run by ``tests/test_rostest_suites.py``, each
with its own master on its own port.
"""
from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")
