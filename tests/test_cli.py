"""experiments.cli: dataclass flags, with booleans that mean what they say."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import pytest

from experiments.cli import add_dataclass_args, config_from_args


@dataclass
class _Cfg:
    steps: int = 3
    rate: float = 0.5
    name: str = "a"
    fast: bool = True


def test_dataclass_flags_parse_every_type():
    p = argparse.ArgumentParser()
    add_dataclass_args(p, _Cfg())
    assert config_from_args(_Cfg, p.parse_args([])) == _Cfg()
    cfg = config_from_args(_Cfg, p.parse_args(["--steps", "7", "--rate", "2", "--name", "b",
                                                "--fast", "False"]))
    assert cfg == _Cfg(7, 2.0, "b", False)
    for word, want in (("no", False), ("0", False), ("OFF", False), ("yes", True), ("1", True)):
        assert config_from_args(_Cfg, p.parse_args(["--fast", word])).fast is want


def test_bad_boolean_is_named(capsys):
    p = argparse.ArgumentParser()
    add_dataclass_args(p, _Cfg())
    with pytest.raises(SystemExit):
        p.parse_args(["--fast", "maybe"])
    assert "expected true/false" in capsys.readouterr().err
