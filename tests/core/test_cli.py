"""The ``coal`` command line: one command, the core's parser, the study's commands as plugins."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import coal.cli
from coal.cli import COMMAND_GROUP, main

PY = sys.executable
FAST = ["--set", "horizon=3", "--set", "steps=4", "--no-progress"]
RING = {
    "nodes": 4,
    "links": [[0, 1], [1, 2], [2, 3], [3, 0]],
    "sources": [{"node": 0, "max": None}],
    "sinks": [{"node": 2, "max": None}],
}


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = int(exc.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


def test_a_misspelt_key_gets_the_nearest_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, _, err = _run(
        ["run", "--scheme", "dec", "--set", "horizn=12", "--out", str(tmp_path / "r.json")], capsys
    )
    assert rc == 2 and "unknown config key 'horizn' (value 12); did you mean 'horizon'?" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "r.json").exists()
    rc, _, err = _run(
        ["run", "--scheme", "dec", "--set", "zzzz=1", "--out", str(tmp_path / "r.json")], capsys
    )
    assert rc == 2 and "unknown config key 'zzzz' (value 1); allowed keys:" in err
    assert "did you mean" not in err


@pytest.mark.parametrize("key", ["grid_size=5", "source_max=0.1", "input_max=0.2"])
def test_a_grid_key_with_a_network_file_is_refused_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], key: str
) -> None:
    net = tmp_path / "ring.yaml"
    net.write_text(yaml.safe_dump(RING))
    out = tmp_path / "r.json"
    argv = ["run", "--scheme", "dec", "--network", str(net), "--set", key, "--out", str(out)]
    rc, _, err = _run(argv, capsys)
    name = key.partition("=")[0]
    assert rc == 2 and f"{name} is not allowed with --network" in err and str(net) in err
    assert not out.exists()
    # the same key from a --config file
    conf = tmp_path / "c.yaml"
    conf.write_text(f"{name}: {key.partition('=')[2]}\n")
    rc, _, err = _run([*argv[:5], "--config", str(conf), "--out", str(out)], capsys)
    assert rc == 2 and f"{name} is not allowed with --network" in err


def test_a_network_file_without_grid_keys_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    net = tmp_path / "ring.yaml"
    net.write_text(yaml.safe_dump(RING))
    out = tmp_path / "deep" / "r.json"
    rc, _, err = _run(
        ["run", "--scheme", "dec", "--network", str(net), *FAST, "--out", str(out)], capsys
    )
    assert rc == 0, err
    assert json.loads(out.read_text())["config"]["source_max"] is None


def test_cost_with_cen_or_dec_is_ignored_with_a_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.json"
    rc, _, err = _run(["run", "--scheme", "cen", "--cost", "b", *FAST, "--out", str(out)], capsys)
    assert rc == 0 and "note: --cost b is ignored with --scheme cen" in err
    assert json.loads(out.read_text())["scheme"] in ("cen", {"rule": "cen", "cost": None}, "CEN")
    rc, _, err = _run(["run", "--scheme", "coo", *FAST, "--out", str(out)], capsys)
    assert rc == 2 and "--cost is required for --scheme coo" in err


def test_keys_lists_every_enum_value(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(["keys"], capsys)
    assert rc == 0
    pairing = next(line for line in out.splitlines() if line.strip().startswith("pairing "))
    assert "One of: random, imbalance, sequential." in pairing


def test_help_describes_the_package_and_lists_every_command(
    capsys: pytest.CaptureFixture[str],
) -> None:
    rc, out, _ = _run(["--help"], capsys)
    assert rc == 0 and "storage grid" not in out and "--network" in out
    for command in ("run", "keys", "seeds", "sweep", "check", "claims", "readme", "record"):
        assert f"    {command} " in out, command
    rc, out, _ = _run(["run", "--help"], capsys)
    assert "missing parent directories are created" in " ".join(out.split())
    assert "ignored, with a note" in " ".join(out.split())


def test_version_builds_no_parser_and_imports_no_study_nor_solver() -> None:
    code = (
        "import sys\nfrom coal.cli import main\nassert main(['--version']) == 0\n"
        "bad = sorted(m for m in sys.modules if m.startswith(('coal.study', 'cvxpy', 'argcomplete',"
        " 'matplotlib')))\nassert not bad, bad\n"
    )
    proc = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    from coal import __version__

    assert proc.stdout.strip() == f"coal {__version__}"


def test_the_study_commands_come_from_the_entry_point_group() -> None:
    from importlib.metadata import entry_points

    names = {ep.name for ep in entry_points(group=COMMAND_GROUP)}
    assert {"seeds", "study"} <= names, "reinstall coal (make setup) to register them"
    # the study's group brings the robustness sweep's commands with it
    commands = next(
        a for a in coal.cli._parser()._actions if isinstance(a, argparse._SubParsersAction)
    )
    assert {"sweep", "merge", "check", "claims", "readme"} <= set(commands.choices)


def test_study_command_through_coal_equals_the_old_spelling(tmp_path: Path) -> None:
    record = json.dumps({"b": 1, "a": [1.5]})
    new = subprocess.run(
        [PY, "-m", "coal.cli", "record", "--record", record, "--out", str(tmp_path / "new.json")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    old = subprocess.run(
        [PY, "-m", "coal.study.cli", "record", "--record", record, "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert new.returncode == old.returncode == 0, (new.stderr, old.stderr)
    assert (tmp_path / "new.json").read_bytes() == (tmp_path / "o").read_bytes()
    assert "deprecated" not in new.stderr
    assert "`python -m coal.study.cli COMMAND` is deprecated; run `coal COMMAND`" in old.stderr


def test_study_command_errors_carry_the_coal_prog(capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = _run(["check", "--table", "x.json"], capsys)
    assert rc == 2 and "usage: coal check" in err and "required" in err


def test_seeds_takes_the_shared_config_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, _, err = _run(
        [
            "seeds",
            "--scheme",
            "dec",
            "--seeds",
            "0",
            "--set",
            "steepz=3",
            "--out",
            str(tmp_path / "s"),
        ],
        capsys,
    )
    assert rc == 2 and "did you mean 'steps'?" in err
