"""Write a result table as markdown + CSV + JSON, with the provenance of the run beside it."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pointnav_env.provenance import provenance, write_atomic, write_json


def fmt(value: Any, percent: bool = False, digits: int = 2) -> str:
    """A cell: floats rounded (as % when ``percent``), NaN as '-', others as str."""
    if isinstance(value, float):
        if value != value:  # NaN
            return "-"
        return f"{100 * value:.{digits}f}" if percent else f"{value:.{digits + 1}g}"
    return str(value)


def markdown_table(rows: Sequence[dict[str, Any]], columns: Sequence[str],
                   headers: Sequence[str] | None = None, percent: Sequence[str] = ()) -> str:
    """A GitHub markdown table of ``rows`` (dicts) restricted to ``columns``."""
    head = list(headers or columns)
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r.get(c, ""), c in percent) for c in columns) + " |")
    return "\n".join(lines) + "\n"


def write_csv(path: str | Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Every key of ``rows`` (in first-seen order) as the columns of a CSV file, written
    atomically."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
    return write_atomic(path, buf.getvalue())


def write_table(out_dir: str | Path, name: str, rows: Sequence[dict[str, Any]],
                columns: Sequence[str], config: dict[str, Any], title: str,
                headers: Sequence[str] | None = None, percent: Sequence[str] = (),
                notes: str = "", extra: dict[str, Any] | None = None) -> dict[str, Path]:
    """Write ``<name>.md`` (title, table, notes, provenance), ``<name>.csv`` (all keys of
    the rows) and ``<name>.json`` (rows, config, provenance, ``extra``) under ``out_dir``."""
    out = Path(out_dir)
    prov = provenance(config)
    md = f"# {title}\n\n" + markdown_table(rows, columns, headers, percent)
    if notes:
        md += "\n" + notes.strip() + "\n"
    md += (f"\nProduced by `{prov['command']}` at code version `{prov['code_version']}`; "
           f"config and machine in `{name}.json`.\n")
    paths = {"md": write_atomic(out / f"{name}.md", md),
             "csv": write_csv(out / f"{name}.csv", rows),
             "json": write_json(out / f"{name}.json", {"title": title, "rows": list(rows),
                                                      **(extra or {}), **prov})}
    return paths
