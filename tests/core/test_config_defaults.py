"""The packaged defaults are parsed once per version of the file, and handed out as copies."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import coal.config as config
from coal.config import ConfigError, load_config


@pytest.fixture
def defaults(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of defaults.yaml standing in for the packaged one."""
    path = tmp_path / "defaults.yaml"
    path.write_text(config.DEFAULTS_PATH.read_text())
    monkeypatch.setattr(config, "DEFAULTS_PATH", path)
    return path


def test_a_caller_mutating_its_defaults_changes_no_other_load(defaults: Path) -> None:
    first = config._packaged_defaults()
    horizon = first["horizon"]
    first["horizon"] = horizon + 7
    assert config._packaged_defaults()["horizon"] == horizon
    assert load_config().horizon == horizon


def test_an_edited_defaults_file_is_read_again(defaults: Path) -> None:
    horizon = load_config().horizon
    text = defaults.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("horizon:"))
    defaults.write_text(text.replace(line, f"horizon: {horizon + 1}", 1))
    st = defaults.stat()
    # the same size would be possible; a different mtime is what a real edit brings
    os.utime(defaults, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert load_config().horizon == horizon + 1


def test_a_missing_defaults_file_is_a_config_error(defaults: Path) -> None:
    defaults.unlink()
    with pytest.raises(ConfigError, match=r"cannot read config file .*defaults\.yaml"):
        load_config()
