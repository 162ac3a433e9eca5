"""Check lab 8's launch arguments before any node starts: ``name=value`` pairs, empty values = defaults.

``L8_admittance.launch`` runs it as a ``<param command=...>``, so that a bad
value stops ``roslaunch`` at once, non-zero, with this message (a required
node that exits does not change roslaunch's exit code). Prints the checked
exercise on success; exit code 2 and the reason on standard error otherwise.
``cpu`` (the CPU of the lockstep pair) and ``gui`` are the launch's own
arguments, not parameters of the lab node: checked here, not passed on.
"""

from __future__ import annotations

import sys

from base_controllers.transports.cpu_placement import CPU_ARG, check_placement
from base_controllers.utils.parameters import ConfigError
from lab_exercises.L8_admittance import load_parameters


def parse_pairs(argv: list[str]) -> dict[str, str]:
    """``["Kx=600", "Dx="]`` -> ``{"Kx": "600"}`` (empty values dropped); ConfigError on a word without '='."""
    values: dict[str, str] = {}
    for word in argv:
        name, sep, value = word.partition("=")
        if not sep or not name:
            raise ConfigError(f"expected name=value, got {word!r}")
        if value != "":
            values[name] = value
    return values


def main(argv: list[str] | None = None) -> int:
    try:
        given = parse_pairs(sys.argv[1:] if argv is None else argv)
        check_placement(given.pop(CPU_ARG, ""), given.pop("gui", ""))
        lab, robot = load_parameters(given.get, set(given))
    except ConfigError as exc:
        sys.stderr.write(f"\nL8_admittance: refusing to start: {exc}\n\n")
        return 2
    sys.stdout.write(f"exercise {lab['exercise']}, control_type {robot['control_type']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
