"""argparse from a config dataclass: one ``--kebab-case`` flag per field, defaults in code."""

from __future__ import annotations

import argparse
from dataclasses import asdict, fields
from typing import Any, TypeVar

T = TypeVar("T")


def add_dataclass_args(parser: argparse.ArgumentParser, defaults: Any) -> None:
    """Add ``--field-name`` (typed like its default) for every field of ``defaults``."""
    for name, value in asdict(defaults).items():
        parser.add_argument("--" + name.replace("_", "-"), type=type(value), default=value)


def config_from_args(cls: type[T], args: argparse.Namespace) -> T:
    """An instance of dataclass ``cls`` from the flags added by :func:`add_dataclass_args`."""
    return cls(**{f.name: getattr(args, f.name) for f in fields(cls)})
