"""Bad input is refused clearly, solver faults are reported and leave no artifact (issue 6).

Every bad input goes through the real command line (``coal.cli.main``): it must
exit non-zero before any simulation runs, print one message on stderr naming
the key, the value and what is allowed, print no traceback and write no file.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import subprocess
import sys
from pathlib import Path

import pytest

import coal.cli
from coal import Config, ConfigError, load_config, simulate
from coal.cli import main
from coal.coalitions import Coalition
from coal.mpc import PlayerMPC, SolverError
from coal.simulate import ControllerBank

COAL = Path(sys.executable).with_name("coal")

#: ``--set`` overrides that must be refused: (override, key, value as printed, what is allowed).
BAD_OVERRIDES = [
    ("horizon=-1", "horizon", "-1", ">= 1"),
    ("horizon=0", "horizon", "0", ">= 1"),
    ("horizon=2.5", "horizon", "2.5", "integer"),
    ("horizon=abc", "horizon", "'abc'", "integer"),
    ("horizon=true", "horizon", "True", "integer"),
    ("horizon=.inf", "horizon", "inf", "finite"),
    ("horizon=", "horizon", "None", "integer"),
    ("grid_size=0", "grid_size", "0", ">= 2"),
    ("grid_size=1", "grid_size", "1", ">= 2"),
    ("grid_size=3.5", "grid_size", "3.5", "integer"),
    ("sampling_time=0", "sampling_time", "0", "> 0"),
    ("sampling_time=-0.5", "sampling_time", "-0.5", "> 0"),
    ("sampling_time=.nan", "sampling_time", "nan", "finite"),
    ("initial_state=.nan", "initial_state", "nan", "finite"),
    ("initial_state=.inf", "initial_state", "inf", "finite"),
    ("initial_state=-.inf", "initial_state", "-inf", "finite"),
    ("initial_state=1.0e+400", "initial_state", "inf", "finite"),  # overflows to inf
    ("initial_state=nan", "initial_state", "'nan'", "number"),  # YAML reads this as text
    ("setpoint=.nan", "setpoint", "nan", "finite"),
    ("setpoint=.inf", "setpoint", "inf", "finite"),
    ("setpoint=-.inf", "setpoint", "-inf", "finite"),
    ("state_weight=-1", "state_weight", "-1", ">= 0"),
    ("state_weight=.inf", "state_weight", "inf", "finite"),
    ("input_weight=-0.1", "input_weight", "-0.1", ">= 0"),
    ("input_max=-1", "input_max", "-1", "> 0"),
    ("input_max=0", "input_max", "0", "> 0"),
    ("input_max=.nan", "input_max", "nan", "finite"),
    ("source_max=-2", "source_max", "-2", "> 0"),
    ("steps=0", "steps", "0", ">= 1"),
    ("steps=-3", "steps", "-3", ">= 1"),
    ("coalition_lifetime=0", "coalition_lifetime", "0", ">= 1"),
    ("coalition_lifetime=-2", "coalition_lifetime", "-2", ">= 1"),
    ("bargaining_period=0", "bargaining_period", "0", ">= 1"),
    ("bargaining_period=-1", "bargaining_period", "-1", ">= 1"),
    ("pairing=greedy", "pairing", "'greedy'", "'random', 'imbalance', 'sequential'"),
    ("seed=-1", "seed", "-1", ">= 0"),
    ("standing_chi=half", "standing_chi", "'half'", "'index', 'zero'"),
    ("table_cost=total", "table_cost", "'total'", "'stage', 'stage_plus_chi'"),
    ("polish=maybe", "polish", "'maybe'", "boolean"),
    ("state_weight=true", "state_weight", "True", "number"),
    ("steps=true", "steps", "True", "integer"),
    ("input_max=true", "input_max", "True", "number or null"),
    ("seed=1.5", "seed", "1.5", "integer"),
    ("setpoint=[0.5]", "setpoint", "[0.5]", "number"),
    ("initial_state={}", "initial_state", "{}", "number"),
    ("polish=1", "polish", "1", "boolean"),
    ("pairing=1", "pairing", "1", "'random', 'imbalance', 'sequential'"),
    ("foo=1", "foo", "1", "allowed keys: bargaining_period"),
    ("Horizon=10", "Horizon", "10", "allowed keys: bargaining_period"),
]

#: Bad config files: (file content, what the message must contain).
BAD_FILES = [
    ("horizon: [1, 2\n", ("not valid YAML",)),  # unclosed flow sequence
    ("horizon: 10\n  steps: 5\n", ("not valid YAML",)),  # bad indentation
    ("grid_size: 4\n\tsteps: 5\n", ("not valid YAML",)),  # a tab
    ("- horizon: 10\n", ("mapping", "list")),  # a list, not a mapping
    ("horizon: -1\n", ("'horizon'", "-1", ">= 1")),
    ("unknown_key: 3\n", ("'unknown_key'", "3", "allowed keys")),
]

#: Bad command lines: (arguments after ``run``, what the message must contain).
BAD_ARGUMENTS = [
    (["--scheme", "xyz"], ("--scheme", "'xyz'", "'cen'", "'cir'")),
    (["--scheme", "COO", "--cost", "b"], ("--scheme", "'COO'", "'coo'")),
    (["--scheme", "coo", "--cost", "c"], ("--cost", "'c'", "'a'", "'b'")),
    (["--scheme", "coo"], ("--cost", "coo", "a, b")),  # coalitional schemes need a cost
    (["--scheme", "dec", "--set", "horizon"], ("'horizon'", "KEY=VALUE")),
    (["--scheme", "dec", "--set", "horizon=[1"], ("'horizon=[1'", "YAML")),
    (["--scheme", "dec", "--config", "/nonexistent/coal.yaml"], ("/nonexistent/coal.yaml",)),
]


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Run ``coal`` in-process; argparse's own errors exit through SystemExit."""
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Refusal must come before any simulation runs."""

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("a simulation ran on bad input")

    monkeypatch.setattr(coal.cli, "simulate", forbidden)


def _assert_refused(rc: int, out: str, err: str, must: tuple[str, ...], out_file: Path) -> None:
    assert rc != 0
    assert "Traceback" not in err and "Traceback" not in out
    assert err.strip(), "no message on stderr"
    for text in must:
        assert text in err, f"{text!r} missing from: {err}"
    assert not out_file.exists(), "a refused run wrote a result file"
    assert not list(out_file.parent.glob(f".{out_file.name}*")), "a temporary file was left"


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(("override", "key", "value", "allowed"), BAD_OVERRIDES)
def test_bad_override_is_refused(
    override: str,
    key: str,
    value: str,
    allowed: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out_file = tmp_path / "r.json"
    rc, out, err = _cli(
        ["run", "--scheme", "coo", "--cost", "b", "--set", override, "--out", str(out_file)],
        capsys,
    )
    _assert_refused(rc, out, err, (f"'{key}'", value, allowed), out_file)
    assert err.count("\n") == 1 and err.startswith("coal: error:")  # one clear line


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(("content", "must"), BAD_FILES)
def test_bad_config_file_is_refused(
    content: str, must: tuple[str, ...], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg, out_file = tmp_path / "bad.yaml", tmp_path / "r.json"
    cfg.write_text(content)
    rc, out, err = _cli(
        ["run", "--scheme", "dec", "--config", str(cfg), "--out", str(out_file)], capsys
    )
    _assert_refused(rc, out, err, must, out_file)


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(
    ("content", "must"),
    [
        pytest.param(
            b"1: 2\nfoo: 3\n",
            ("unknown config key",),
            id="mixed-key-types",
        ),
        pytest.param(
            b"\xff\xfe horizon: 3\n",
            ("bad.yaml",),
            id="not-utf8",
        ),
        pytest.param(b"? [1, 2]\n: 3\n", ("not valid YAML",), id="unhashable-key"),
        pytest.param(b"horizon: {a: 1}\n", ("'horizon'", "integer"), id="mapping-value"),
    ],
)
def test_odd_config_file_is_refused(
    content: bytes, must: tuple[str, ...], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg, out_file = tmp_path / "bad.yaml", tmp_path / "r.json"
    cfg.write_bytes(content)
    rc, out, err = _cli(
        ["run", "--scheme", "dec", "--config", str(cfg), "--out", str(out_file)], capsys
    )
    _assert_refused(rc, out, err, must, out_file)


@pytest.mark.parametrize("where", ["directory", "below-a-file"])
def test_unwritable_out_is_refused(
    where: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "d").mkdir()
    (tmp_path / "f").write_text("")
    out = tmp_path / ("d" if where == "directory" else "f/r.json")
    argv = ["run", "--scheme", "dec", "--set", "grid_size=2", "--set", "steps=1"]
    rc, _, err = _cli([*argv, "--out", str(out)], capsys)
    assert rc != 0 and "Traceback" not in err
    assert "--out" in err and str(out) in err
    assert sorted(os.listdir(tmp_path)) == ["d", "f"] and not os.listdir(tmp_path / "d")


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(("args", "must"), BAD_ARGUMENTS)
def test_bad_command_line_is_refused(
    args: list[str], must: tuple[str, ...], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_file = tmp_path / "r.json"
    rc, out, err = _cli(["run", *args, "--out", str(out_file)], capsys)
    _assert_refused(rc, out, err, must, out_file)


def test_bad_seed_list_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "s.json"
    argv = ["seeds", "--scheme", "coo", "--cost", "b", "--seeds", "0", "-1", "--out"]
    rc, out, err = _cli([*argv, str(out_file)], capsys)
    _assert_refused(rc, out, err, ("--seeds", "-1", ">= 0"), out_file)


def test_refusal_from_a_real_process(tmp_path: Path) -> None:
    """The installed ``coal`` script exits non-zero with a message and no traceback."""
    out_file = tmp_path / "r.json"
    proc = subprocess.run(
        [
            str(COAL),
            "run",
            "--scheme",
            "coo",
            "--cost",
            "b",
            "--set",
            "horizon=-1",
            "--out",
            str(out_file),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "'horizon'" in proc.stderr and "-1" in proc.stderr and ">= 1" in proc.stderr
    assert not out_file.exists()


def test_good_config_file_and_empty_file_are_accepted(tmp_path: Path) -> None:
    """The refusals above are not blanket refusals: valid files load."""
    (tmp_path / "ok.yaml").write_text("horizon: 7\nsteps: 3\ninput_max: null\n")
    (tmp_path / "empty.yaml").write_text("")
    ok = load_config(tmp_path / "ok.yaml")
    assert (ok.horizon, ok.steps, ok.input_max) == (7, 3, None)
    assert load_config(tmp_path / "empty.yaml") == load_config()


def test_integral_floats_are_read_as_integers() -> None:
    """JSON Schema counts 4.0 as an integer; the Config then holds the int 4."""
    c = load_config(overrides={"grid_size": 4.0, "horizon": 10.0, "sampling_time": 1})
    assert type(c.grid_size) is int and type(c.horizon) is int
    assert type(c.sampling_time) is float


def test_config_is_frozen_and_validated_on_every_route() -> None:
    c = load_config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.horizon = 3  # type: ignore[misc]
    with pytest.raises(ConfigError, match="'horizon' = -1"):
        c.replace(horizon=-1)
    with pytest.raises(ConfigError, match="'steps' = 0"):
        Config(**{**c.to_dict(), "steps": 0})
    with pytest.raises(ConfigError, match="unknown config key 'nope'"):
        c.replace(nope=1)
    with pytest.raises(ConfigError, match="'setpoint' = nan"):
        load_config(overrides={"setpoint": float("nan")})


# -- solver faults (issue 6, item 2) -----------------------------------------------------------

FAULT = {"max_iter": 1}
TINY = {"grid_size": 2, "horizon": 3, "steps": 4}


@pytest.mark.parametrize(
    ("scheme", "cost", "label"),
    [("cen", None, "CEN"), ("dec", None, "DEC"), ("coo", "a", "COO(a)"), ("cir", "b", "CIR(b)")],
)
def test_solver_fault_names_scheme_step_player_status(
    scheme: str, cost: str | None, label: str
) -> None:
    config = load_config(overrides=TINY)
    with pytest.raises(SolverError) as info:
        simulate(config, scheme, cost, solver_settings=FAULT)
    err = info.value
    assert (err.scheme, err.step, err.status) == (label, 0, "MaxIterations")
    assert err.nodes and set(err.nodes) <= set(range(4))
    if scheme == "cen":
        assert err.nodes == (0, 1, 2, 3)
    message = str(err)
    for text in (label, "step 0", f"player {list(err.nodes)}", "'MaxIterations'"):
        assert text in message, message


def test_solver_fault_reports_other_statuses() -> None:
    config = load_config(overrides=TINY)
    with pytest.raises(SolverError, match="MaxTime") as info:
        simulate(config, "dec", solver_settings={"time_limit": 1e-12})
    assert info.value.status == "MaxTime"


def _fail_at(monkeypatch: pytest.MonkeyPatch, step: int, call: int) -> list[tuple[int, ...]]:
    """Make the ``call``-th QP of closed-loop step ``step`` fail; return who was solving."""
    state = {"step": -1, "calls": 0}
    who: list[tuple[int, ...]] = []
    begin, solve = ControllerBank.begin_step, PlayerMPC.solve

    def begin_step(self: ControllerBank, k: int) -> None:
        state["step"], state["calls"] = k, 0
        begin(self, k)

    def failing_solve(self: PlayerMPC, x0: object) -> object:
        state["calls"] += 1
        if state["step"] == step and state["calls"] == call:
            who.append(self.nodes)
            raise SolverError(self.nodes, "InsufficientProgress")
        return solve(self, x0)  # type: ignore[arg-type]

    monkeypatch.setattr(ControllerBank, "begin_step", begin_step)
    monkeypatch.setattr(PlayerMPC, "solve", failing_solve)
    return who


@pytest.mark.parametrize(
    ("scheme", "cost", "call"), [("dec", None, 3), ("coo", "b", 1), ("cir", "a", 1)]
)
def test_solver_fault_mid_run_names_that_step(
    scheme: str, cost: str | None, call: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    config = load_config(overrides={**TINY, "steps": 6})
    who = _fail_at(monkeypatch, step=3, call=call)
    with pytest.raises(SolverError) as info:
        simulate(config, scheme, cost)
    err = info.value
    assert (err.step, err.status, err.nodes) == (3, "InsufficientProgress", who[0])
    if scheme == "dec":
        assert err.nodes == (2,)  # the third player solved at that step
    assert "step 3" in str(err) and f"player {list(who[0])}" in str(err)


def _faulty_cli(monkeypatch: pytest.MonkeyPatch, **settings: object) -> None:
    """Let ``coal run`` pass Clarabel settings to simulate (the CLI has no option for it)."""
    monkeypatch.setattr(coal.cli, "simulate", functools.partial(simulate, solver_settings=settings))


@pytest.mark.parametrize(("scheme", "cost"), [("cen", None), ("coo", "b")])
def test_cli_solver_fault_writes_no_result(
    scheme: str,
    cost: str | None,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _faulty_cli(monkeypatch, **FAULT)
    out_file = tmp_path / "r.json"
    argv = ["run", "--scheme", scheme, *(["--cost", cost] if cost else [])]
    argv += ["--set", "grid_size=2", "--set", "steps=3", "--out", str(out_file)]
    rc, out, err = _cli(argv, capsys)
    label = scheme.upper() + (f"({cost})" if cost else "")
    _assert_refused(rc, out, err, (label, "step 0", "player [", "MaxIterations"), out_file)
    assert os.listdir(tmp_path) == []


def test_cli_fault_mid_run_keeps_an_earlier_result_intact(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    out_file = tmp_path / "r.json"
    out_file.write_text("earlier result\n")
    _fail_at(monkeypatch, step=2, call=1)
    argv = ["run", "--scheme", "coo", "--cost", "a", "--set", "grid_size=2", "--set", "steps=5"]
    rc, _, err = _cli([*argv, "--out", str(out_file)], capsys)
    assert rc != 0 and "step 2" in err and "Traceback" not in err
    assert out_file.read_text() == "earlier result\n"
    assert sorted(os.listdir(tmp_path)) == ["r.json"]


def test_seeds_solver_fault_writes_no_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _fail_at(monkeypatch, step=1, call=1)
    out_file = tmp_path / "s.json"
    argv = ["seeds", "--scheme", "coo", "--cost", "b", "--set", "grid_size=2", "--set", "steps=3"]
    rc, _, err = _cli([*argv, "--seeds", "0", "1", "--out", str(out_file)], capsys)
    assert rc != 0 and "step 1" in err and "Traceback" not in err
    assert os.listdir(tmp_path) == []


def test_solver_fault_from_a_real_process(tmp_path: Path) -> None:
    """End to end: a fault in a real ``coal run`` exits 2 with the message and no traceback."""
    out_file = tmp_path / "r.json"
    script = (
        "import functools, sys\n"
        "import coal.cli\n"
        "from coal.simulate import simulate\n"
        "coal.cli.simulate = functools.partial(simulate, "
        "solver_settings={'max_iter': 1})\n"
        "sys.exit(coal.cli.main(sys.argv[1:]))\n"
    )
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            script,
            "run",
            "--scheme",
            "dec",
            "--set",
            "grid_size=2",
            "--out",
            str(out_file),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    for text in ("DEC", "step 0", "player [", "MaxIterations"):
        assert text in proc.stderr
    assert not out_file.exists()


# -- the initial structure is input too --------------------------------------------------------

_C = Coalition


@pytest.mark.parametrize(
    "structure",
    [
        pytest.param((_C(frozenset({0, 1}), frozenset({(0, 1)}), 0),), id="misses-nodes"),
        pytest.param(
            (_C(frozenset({0, 3}), frozenset(), 0), _C(frozenset({1})), _C(frozenset({2}))),
            id="disconnected",
        ),
        pytest.param(
            (
                _C(frozenset({0, 1}), frozenset({(0, 1)}), 0),
                _C(frozenset({1, 2, 3}), frozenset({(1, 3), (2, 3)}), 0),
            ),
            id="overlapping",
        ),
        pytest.param(  # (0, 3) is a diagonal of the 2x2 grid, not a link
            (_C(frozenset({0, 3}), frozenset({(0, 3)}), 0), _C(frozenset({1})), _C(frozenset({2}))),
            id="not-a-network-link",
        ),
        pytest.param(  # four links around the square: a cycle, index (b) would overcharge
            (_C(frozenset(range(4)), frozenset({(0, 1), (0, 2), (1, 3), (2, 3)}), 0),),
            id="cycle",
        ),
        pytest.param(
            (_C(frozenset({0, 1}), frozenset({(1, 3)}), 0), _C(frozenset({2})), _C(frozenset({3}))),
            id="link-leaves-the-player",
        ),
        pytest.param(
            (_C(frozenset({0, 1, 2, 3, 4}), frozenset({(0, 1), (0, 2), (1, 3), (3, 4)}), 0),),
            id="node-outside-the-grid",
        ),
    ],
)
def test_invalid_initial_structure_is_refused(structure: tuple[Coalition, ...]) -> None:
    config = load_config(overrides={"grid_size": 2, "steps": 2, "horizon": 2})
    with pytest.raises(ValueError, match="initial_structure"):
        simulate(config, "coo", "b", initial_structure=structure)
