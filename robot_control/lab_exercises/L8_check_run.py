"""Exit status of a finished lab run, from its ``summary.json`` (what ``make run`` ends with).

    python -m lab_exercises.L8_check_run RESULTS_DIR

roslaunch exits 0 however its nodes ended: this exits 0 when the run's
``summary.json`` reports no error, 1 with the lab's reason when it does, 1
when there is no readable summary (the lab did not get to write one).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


def run_status(folder: Path) -> tuple[int, str]:
    """(exit status, message) of the run whose results are in ``folder``; the message is empty on success."""
    summary = folder / "summary.json"
    try:
        data = json.loads(summary.read_text())
    except FileNotFoundError:
        return 1, f"the lab wrote no {summary}: it did not finish (see its log above)"
    except (OSError, ValueError) as exc:
        return 1, f"{summary} cannot be read: {exc}"
    error = data.get("error") if isinstance(data, dict) else "summary.json is not a JSON object"
    if error:
        return 1, f"the lab failed: {error}"
    return 0, ""


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        sys.stderr.write("usage: python -m lab_exercises.L8_check_run RESULTS_DIR\n")
        return 2
    status, message = run_status(Path(args[0]))
    if message:
        sys.stderr.write(f"L8_check_run: {message}\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
