"""The command line, ``python -m pointnav_env.scenes.sweethome``: ``--list`` prints the
entries per category and library and the excluded ones per reason; ``--prebuild`` loads
every model once into the cache and reports failures."""

from __future__ import annotations

import argparse
import collections
import time
from collections.abc import Sequence
from pathlib import Path

from pointnav_env.scenes.sweethome.catalog import (
    EXCLUDED_LIBRARIES,
    SweetHomeCatalog,
    prebuild_cache,
)

# --- command line -----------------------------------------------------------------------

def _print_counts(catalog: SweetHomeCatalog, show_excluded: bool) -> None:
    libs = catalog.libraries
    counts = collections.Counter((e.category, e.library) for e in catalog.entries)
    cats = sorted({e.category for e in catalog.entries})
    width = max(len(x) for x in libs)
    print(f"{'category':16s}" + "".join(f"{x:>{width + 1}s}" for x in libs) + "   total")
    for c in cats:
        row = [counts[(c, x)] for x in libs]
        print(f"{c:16s}" + "".join(f"{n:>{width + 1}d}" for n in row) + f"{sum(row):8d}")
    totals = [sum(counts[(c, x)] for c in cats) for x in libs]
    print(f"{'total':16s}" + "".join(f"{n:>{width + 1}d}" for n in totals)
          + f"{sum(totals):8d}")
    reasons = collections.Counter(r for _, r in catalog.excluded)
    print(f"\nexcluded {len(catalog.excluded)} entries (and the libraries "
          f"{list(EXCLUDED_LIBRARIES)}):")
    for r, n in reasons.most_common():
        print(f"  {n:4d}  {r}")
    if show_excluded:
        for eid, r in catalog.excluded:
            print(f"    {eid}: {r}")


def main(argv: Sequence[str] | None = None) -> int:
    from pointnav_env.scenes import sweethome as package  # lazy import: its docstring

    ap = argparse.ArgumentParser(prog="python -m pointnav_env.scenes.sweethome",
                                 description=package.__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="counts per category and library")
    ap.add_argument("--prebuild", action="store_true", help="load every model into the cache")
    ap.add_argument("--catalog-path", type=Path, default=None)
    ap.add_argument("--cache-dir", type=Path, default=None)
    ap.add_argument("--libraries", nargs="*", default=None)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--show-excluded", action="store_true")
    args = ap.parse_args(argv)
    catalog = SweetHomeCatalog.open(args.catalog_path, libraries=args.libraries,
                                    cache_dir=args.cache_dir)
    if args.list or not args.prebuild:
        _print_counts(catalog, args.show_excluded)
    if args.prebuild:
        t0 = time.perf_counter()
        failures = prebuild_cache(catalog, workers=args.workers)
        print(f"\nprebuilt {len(catalog.entries)} models into {catalog.cache_dir} in "
              f"{time.perf_counter() - t0:.1f} s; {len(failures)} failed")
        for eid, reason in failures:
            print(f"  {eid}: {reason}")
        return 1 if failures else 0
    return 0
