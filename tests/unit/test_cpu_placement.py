"""The launch argument ``cpu`` (the CPU of the lockstep pair): its check, and the launch files' use of it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from base_controllers.transports.cpu_placement import CPU_ARG, check_placement, main, parse_cpu, usable_cpus
from base_controllers.utils.parameters import ConfigError
from lab_exercises import L8_check_config

LAUNCH = Path(__file__).resolve().parents[2] / "launch"


@pytest.mark.parametrize("value", ["", "  ", "none", " none ", "auto", "auto "])
def test_auto_none_and_empty_fix_no_cpu(value: str) -> None:
    assert parse_cpu(value, {0, 1}) is None
    assert check_placement(value, "true") is None  # nor are they refused with the window


def test_a_usable_cpu_is_taken() -> None:
    assert parse_cpu("1", {0, 1}) == 1
    assert parse_cpu(" 0 ", {0, 1}) == 0


@pytest.mark.parametrize("value", ["abc", "1.5", "0,1", "0-1", "one", "1e0"])
def test_a_value_that_is_not_a_cpu_number_is_refused_by_name(value: str) -> None:
    with pytest.raises(ConfigError, match=rf"launch argument 'cpu': '{value}' is not a CPU number \(give one of 0, 1"):
        parse_cpu(value, {0, 1})


@pytest.mark.parametrize("value", ["2", "-1", "64"])
def test_a_cpu_this_machine_cannot_use_is_refused_with_the_usable_ones(value: str) -> None:
    with pytest.raises(
        ConfigError, match=rf"launch argument 'cpu': CPU {value} is not available here \(usable: 0, 1\)"
    ):
        parse_cpu(value, {0, 1})


def test_the_usable_cpus_are_this_process_affinity() -> None:
    assert usable_cpus() == os.sched_getaffinity(0)
    first = min(usable_cpus())
    assert parse_cpu(str(first)) == first
    with pytest.raises(ConfigError, match="not available here"):
        parse_cpu(str(max(usable_cpus()) + 1))


def test_without_linux_affinity_the_argument_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delattr(os, "sched_getaffinity")
    with pytest.raises(ConfigError, match="launch argument 'cpu': CPU placement needs Linux"):
        parse_cpu("0")
    assert parse_cpu("") is None  # no fixed CPU needs nothing
    assert parse_cpu("auto") is None


def test_the_module_check_prints_the_cpu_or_refuses(capsys: pytest.CaptureFixture[str]) -> None:
    first = min(usable_cpus())
    assert main([f"cpu={first}", "gui=false"]) == 0
    assert capsys.readouterr().out == str(first)
    assert main(["cpu=", "gui=true"]) == 0
    assert capsys.readouterr().out == ""
    assert main(["cpu=x", "gui=false"]) == 2
    assert "launch argument 'cpu': 'x' is not a CPU number" in capsys.readouterr().err
    assert main([f"cpu={first}", "gui=true"]) == 2
    assert "refused with gui:=true" in capsys.readouterr().err


@pytest.mark.parametrize("gui", ["true", "True", "1", "yes"])
def test_a_cpu_with_the_pybullet_window_is_refused(gui: str) -> None:
    """The window's thread never waits: on the pair's CPU the lockstep loop ran at 24 ticks/s (608 without cpu)."""
    first = min(usable_cpus())
    with pytest.raises(ConfigError, match=rf"launch argument 'cpu': {first} is refused with gui:=true"):
        check_placement(str(first), gui)
    assert check_placement("", gui) is None


@pytest.mark.parametrize("gui", ["", "false", "0", "False"])
def test_a_cpu_without_the_window_is_taken(gui: str) -> None:
    first = min(usable_cpus())
    assert check_placement(str(first), gui) == first


def test_the_lab_launch_check_refuses_a_bad_cpu_and_passes_a_good_one(capsys: pytest.CaptureFixture[str]) -> None:
    assert L8_check_config.main(["exercise=2.3", "cpu=nope"]) == 2
    assert "refusing to start: launch argument 'cpu': 'nope' is not a CPU number" in capsys.readouterr().err
    assert L8_check_config.main(["exercise=2.3", f"cpu={max(usable_cpus()) + 1}"]) == 2
    assert "not available here" in capsys.readouterr().err
    # cpu is the launch's own argument: not passed to the lab's parameters (which refuse unknown names)
    assert L8_check_config.main(["exercise=2.3", f"cpu={min(usable_cpus())}"]) == 0
    assert L8_check_config.main(["exercise=2.3", "cpu=", "gui=true"]) == 0
    assert L8_check_config.main(["exercise=2.3", f"cpu={min(usable_cpus())}", "gui=true"]) == 2
    assert "refused with gui:=true" in capsys.readouterr().err


def test_the_simulator_launch_check_runs_as_a_command() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "base_controllers.transports.cpu_placement", "cpu=9999", "gui=false"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert "launch argument 'cpu': CPU 9999 is not available here" in result.stderr


def _launch_config(launch: str, *argv: str) -> Any:
    """The launch file as roslaunch resolves it (the argument checks run, no node starts)."""
    import roslaunch.config
    import roslaunch.xmlloader

    config = roslaunch.config.ROSLaunchConfig()
    roslaunch.xmlloader.XmlLoader().load(str(LAUNCH / launch), config, argv=list(argv), verbose=False)
    return config


def _prefixes(launch: str, *argv: str) -> dict[str, str | None]:
    """Each node's launch-prefix."""
    return {node.type: node.launch_prefix for node in _launch_config(launch, *argv).nodes}


def test_both_nodes_of_the_pair_start_on_the_cpu_given() -> None:
    cpu = min(usable_cpus())
    pair = {"ros_impedance_controller_node.py": f"taskset -c {cpu}", "L8_admittance.py": f"taskset -c {cpu}"}
    assert _prefixes("L8_admittance.launch", f"{CPU_ARG}:={cpu}") == pair
    assert _prefixes("L8_admittance.launch") == dict.fromkeys(pair)  # default (auto): placed by the lab node
    assert _prefixes("L8_admittance.launch", f"{CPU_ARG}:=none") == dict.fromkeys(pair)


def test_the_lab_launch_prefix_runs_the_lab_node_under_it_after_the_cpu_placement() -> None:
    cpu = min(usable_cpus())
    probe = "python3 probe.py out.json"
    prefixes = _prefixes("L8_admittance.launch", f"lab_launch_prefix:={probe}")
    assert prefixes == {"ros_impedance_controller_node.py": None, "L8_admittance.py": probe}
    prefixes = _prefixes("L8_admittance.launch", f"lab_launch_prefix:={probe}", f"{CPU_ARG}:={cpu}")
    assert prefixes["L8_admittance.py"] == f"taskset -c {cpu} {probe}"
    assert prefixes["ros_impedance_controller_node.py"] == f"taskset -c {cpu}"


def _transport_cpu(*argv: str) -> str:
    """The lab transport's placement parameter as the lab's launch sets it."""
    return _launch_config("L8_admittance.launch", *argv).params["/ros_transport/cpu"].value


def test_the_lab_transport_places_the_pair_by_default_and_never_with_the_window() -> None:
    assert _transport_cpu() == "auto"
    assert _transport_cpu(f"{CPU_ARG}:=auto") == "auto"
    assert _transport_cpu("gui:=true") == "none"
    assert _transport_cpu(f"{CPU_ARG}:=none") == "none"
    assert _transport_cpu(f"{CPU_ARG}:={min(usable_cpus())}") == "none"  # taskset places it


def test_a_bad_cpu_stops_the_simulator_launch_before_any_node() -> None:
    from roslaunch.xmlloader import XmlParseException

    with pytest.raises(XmlParseException, match="checked_cpu"):
        _prefixes("ros_impedance_controller_ur5.launch", f"{CPU_ARG}:=x")
    with pytest.raises(XmlParseException, match="checked_cpu"):
        _prefixes("ros_impedance_controller_ur5.launch", f"{CPU_ARG}:={min(usable_cpus())}", "gui:=true")
