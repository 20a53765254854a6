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


def add_model_args(parser: argparse.ArgumentParser, models: tuple[str, ...]) -> None:
    """``--models a,b,c`` (default ``models``) and repeatable ``--checkpoint NAME=PATH``
    (a model's weights other than the shipped ones); read them with :func:`models_from_args`."""
    parser.add_argument("--models", default=",".join(models),
                        help="comma-separated model names (default: %(default)s)")
    parser.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH",
                        help="weights of model NAME (default: the shipped ones)")


def models_from_args(parser: argparse.ArgumentParser, args: argparse.Namespace
                     ) -> tuple[tuple[str, ...], dict[str, str]]:
    """(model names, {name: checkpoint path}) from :func:`add_model_args`' flags; an argparse
    error for a ``--checkpoint`` without ``=``."""
    bad = [kv for kv in args.checkpoint if "=" not in kv]
    if bad:
        parser.error(f"--checkpoint takes NAME=PATH, got {bad[0]!r}")
    models = tuple(m.strip() for m in args.models.split(",") if m.strip())
    return models, dict(kv.split("=", 1) for kv in args.checkpoint)


def add_parallel_args(parser: argparse.ArgumentParser, what: str, workers: int = 1) -> None:
    """``--workers N`` (``what`` in parallel processes) and ``--ray [ADDRESS]`` (``what`` on
    a Ray cluster; read the actor count with :func:`experiments.ray_pool.ray_actors`)."""
    parser.add_argument("--workers", type=int, default=workers,
                        help=f"{what} in parallel processes (with --ray: actors, if > 1; "
                             "default one per CPU of the cluster)")
    parser.add_argument("--ray", nargs="?", const="auto", default="", metavar="ADDRESS",
                        help=f"{what} on a Ray cluster: auto (the cluster this machine belongs "
                             "to; the default), local (a private one for this run), or "
                             "HOST:PORT (needs pip install -e '.[ray]')")
