"""argparse from a config dataclass: one ``--kebab-case`` flag per field, defaults in code."""

from __future__ import annotations

import argparse
from dataclasses import asdict, fields
from typing import Any, TypeVar

T = TypeVar("T")


def parse_bool(text: str) -> bool:
    """``true/false``, ``yes/no``, ``on/off``, ``1/0`` (any case) -> bool; else an argparse
    error naming the accepted words (``bool("False")`` would be True)."""
    t = str(text).strip().lower()
    if t in ("true", "yes", "on", "1"):
        return True
    if t in ("false", "no", "off", "0"):
        return False
    raise argparse.ArgumentTypeError(f"expected true/false (or yes/no, on/off, 1/0), got {text!r}")


def add_dataclass_args(parser: argparse.ArgumentParser, defaults: Any) -> None:
    """Add ``--field-name`` (typed like its default; booleans take true/false) for every
    field of ``defaults``."""
    for name, value in asdict(defaults).items():
        typ = parse_bool if isinstance(value, bool) else type(value)
        parser.add_argument("--" + name.replace("_", "-"), type=typ, default=value)


def config_from_args(cls: type[T], args: argparse.Namespace) -> T:
    """An instance of dataclass ``cls`` from the flags added by :func:`add_dataclass_args`."""
    return cls(**{f.name: getattr(args, f.name) for f in fields(cls)})
