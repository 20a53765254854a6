"""The thesis' layout tables and figure, one command each (markdown + CSV + JSON + config):

    python -m experiments.layout_tables --table comparison   # Table 6.1: models x val splits
    python -m experiments.layout_tables --table ablation     # Table 6.2 (needs the ablation runs)
    python -m experiments.layout_tables --table timing       # Table 6.4: params and FPS side by
    side
    python -m experiments.layout_tables --table amodal       # thesis 6.2: hidden vs visible cells
    python -m experiments.layout_tables --table qualitative  # Fig. 6.2: RGB | truth | each model
    python -m experiments.layout_tables --table all

Models come from the shipped weights (``indolayout/weights``) unless ``--runs DIR`` (use
``DIR/<name>/best.pt``) or ``--checkpoint name=path`` says otherwise. Evaluations are cached
under ``<out>/cache`` by checkpoint sha256, split and sample cap, so the tables that share an
evaluation do not repeat it. Every model is scored against the amodal ground truth through the
same 3-class conversion (``indolayout.inference``). The large and shifted splits measure
generalisation: nothing is tuned on them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from experiments.layout_figures import qualitative_grid, timing_rows
from experiments.report import write_table
from indolayout.checkpoints import load_checkpoint
from indolayout.data.dataset import IndoSceneDataset, dataset_hash
from indolayout.evaluate import evaluate_model
from indolayout.models import MODELS as MODEL_SPECS
from indolayout.onnx_backend import load_network
from indolayout.precision import resolve_precision
from indolayout.weights import shipped_path
from pointnav_env.hashing import file_sha256
from pointnav_env.provenance import provenance, write_atomic, write_json

MODELS = ("ans", "occant", "indolayout", "occant_rgbd", "depth_rgb")  # the table's row order
LABELS = {name: spec.label for name, spec in MODEL_SPECS.items()}
VAL_SPLITS = ("main/val", "small/val", "large/val", "shifted/val", "nav/val")
ABLATION = (("base", "ablation_base"), ("+ boundary loss", "ablation_boundary"),
            ("+ discriminator", "ablation_discriminator"),
            ("+ self-attention", "ablation_attention"), ("all", "indolayout"))
METRIC_COLS = ("iou_occupied", "iou_free", "iou_mean", "f1_mean", "ap_mean", "ssim",
               "boundary_iou_mean", "near_wall_recall")
METRIC_HEADERS = ("IoU occ", "IoU free", "mIoU", "F1 mean", "AP mean", "SSIM", "Boundary IoU",
                  "near-wall recall")


def checkpoint_for(name: str, a: argparse.Namespace) -> Path:
    """The checkpoint of model/run ``name``: --checkpoint, else --runs, else shipped."""
    explicit = dict(kv.split("=", 1) for kv in a.checkpoint)
    if name in explicit:
        return Path(explicit[name])
    if a.runs:
        path = Path(a.runs) / name / "best.pt"
        if not path.exists():
            raise FileNotFoundError(f"{path} does not exist; train it with `python -m "
                                    f"experiments.train_suite` or pass --checkpoint {name}=PATH")
        return path
    return shipped_path(name)


def cached_eval(ckpt: Path, split: str, a: argparse.Namespace) -> dict[str, Any]:
    """Evaluation of ``ckpt`` on ``split`` (from the cache when present). The cache is keyed
    by the checkpoint's sha256, the split's manifest hash (a regenerated split is evaluated
    again) and the sample count."""
    sha = file_sha256(ckpt)[:16]
    data_sha = dataset_hash(IndoSceneDataset(a.data, split))
    key = f"{sha}_{split.replace('/', '-')}_{data_sha}_{a.max_samples or 'all'}" + (
        "" if a.precision == "bf16" else f"_{a.precision}") + (  # bf16: the committed key
        "" if a.backend == "torch" else f"_{a.backend}")
    cache = Path(a.out) / "cache" / f"{key}.json"
    if cache.exists():
        res = json.loads(cache.read_text())
        if "near_wall_recall" in res["metrics"] and "frame_counts" in res:  # (older caches
            return res                                                     # predate these)
    model, blob = load_checkpoint(ckpt)
    ds = IndoSceneDataset(a.data, split, image_size=model.config.input_size)
    network = (load_network(blob["class"], model, ckpt) if a.backend == "onnxruntime"
               else None)
    res = evaluate_model(blob["class"], model, ds, max_samples=a.max_samples,
                         batch_size=a.batch_size, progress=True, bf16=a.precision == "bf16",
                         desc=f"{blob['class']} {split}", network=network)
    res.update({"checkpoint": str(ckpt), "sha256_16": sha, "dataset_hash": data_sha,
                "precision": "fp32" if network else a.precision, "backend": a.backend,
                "model": blob["class"],
                "split": split, "train_steps": blob["meta"].get("state", {}).get("step")})
    write_json(cache, res)
    return res


def _config(a: argparse.Namespace, **kw: Any) -> dict[str, Any]:
    return {"data": a.data, "max_samples": a.max_samples, "runs": a.runs,
            "checkpoint": a.checkpoint, "precision": a.precision, "backend": a.backend, **kw}


def training_summary(ckpt: Path) -> dict[str, Any]:
    """What a checkpoint was trained with: encoder (and whether pretrained), train split,
    epochs and steps, from its own metadata."""
    from indolayout.checkpoints import read_checkpoint

    meta = read_checkpoint(ckpt)["meta"]
    tc = meta.get("train_config", {})
    pre = tc.get("encoder_pretrained")
    if pre is None:
        pre = tc.get("encoder") == "efficientnet_lite0"
    return {"encoder": tc.get("encoder", "resnet18"), "pretrained": bool(pre),
            "train_split": tc.get("train_split"), "epochs": tc.get("epochs"),
            "steps": meta.get("state", {}).get("step"), "init_from": tc.get("init_from")}


def comparison(a: argparse.Namespace) -> list[dict[str, Any]]:
    rows, ckpts = [], {}
    for split in a.splits:
        for name in a.models:
            ckpts[name] = str(checkpoint_for(name, a))
            res = cached_eval(Path(ckpts[name]), split, a)
            rows.append({"split": split, "model": LABELS.get(name, name), "key": name,
                         **res["metrics"]})
    trained = {name: training_summary(Path(c)) for name, c in ckpts.items()}
    notes = comparison_notes(rows) + " Training: " + "; ".join(
        f"{LABELS.get(n, n)}: {t['encoder']}{' (ImageNet)' if t['pretrained'] else ' (scratch)'}"
        f", {t['train_split']}, {t['epochs']} epoch(s), {t['steps']} steps"
        + (f", from {t['init_from']}" if t["init_from"] else "")
        for n, t in trained.items()) + ". near-wall recall: true occupied cells within 1 m " \
        "of the camera predicted occupied (argmax). nav/val: unfiltered frames along " \
        "PointNav-like walks (indolayout.data.navwalk)."
    write_table(a.out, "comparison", rows, ["split", "model", *METRIC_COLS],
                _config(a, splits=a.splits, models=a.models, checkpoints=ckpts,
                        trained=trained),
                "Layout estimation on the val splits (Table 6.1), in %",
                ["split", "model", *METRIC_HEADERS], percent=METRIC_COLS, notes=notes)
    return rows


def comparison_notes(rows: list[dict[str, Any]]) -> str:
    """Sentences on the issue's targets, computed from the rows (main/val)."""
    main = {r["key"]: r for r in rows if r["split"] == "main/val"}
    if not {"indolayout", "occant", "ans"} <= set(main):
        return ""
    d1 = 100 * (main["indolayout"]["iou_mean"] - main["occant"]["iou_mean"])
    d2 = 100 * (main["occant"]["iou_mean"] - main["ans"]["iou_mean"])
    f1 = 100 * (main["indolayout"]["f1_mean"] - main["occant"]["f1_mean"])
    return (f"On main/val: IndoLayout - OccAnt RGB = {d1:+.2f} mIoU ({f1:+.2f} F1), OccAnt RGB - "
            f"ANS RGB = {d2:+.2f} mIoU (thesis, on Gibson 4+: +6.36 and +24.24).")


SEED_SUFFIXES = ("", "_seed1", "_seed2")


def ablation(a: argparse.Namespace) -> list[dict[str, Any]]:
    """Table 6.2: per variant its seed-0 run's metrics, the mIoU of every seed found
    (``<run>``, ``<run>_seed1``, ...) with their spread, and the change in mIoU against the
    base on the same frames with a paired per-frame bootstrap interval (seed-0 runs)."""
    from indolayout.metrics import paired_miou_bootstrap, pooled_miou

    evals = {run: _seed_records(run, a) for _, run in ABLATION}
    missing = [run for run, recs in evals.items() if not recs]
    if ABLATION[0][1] in missing:
        raise FileNotFoundError(f"no checkpoint or record of {ABLATION[0][1]} (looked in "
                                f"{a.runs}/ and {Path(a.out) / 'runs'}/); train it with "
                                "`python -m experiments.train_suite --suite ablation_seeds`")
    if missing:
        print(f"note: not trained yet, left out: {', '.join(missing)}", file=sys.stderr)
    base = np.array(evals[ABLATION[0][1]][0]["frame_counts"])
    rows = []
    for label, run in ABLATION:
        if run in missing:
            continue
        seeds = [100 * r["metrics"]["iou_mean"] for r in evals[run]]
        counts = np.array(evals[run][0]["frame_counts"])
        if abs(100 * pooled_miou(counts) - seeds[0]) > 1e-6:
            raise RuntimeError(f"{run}: per-frame counts disagree with the cached mIoU; "
                               f"delete {Path(a.out) / 'cache'} and rerun")
        change = ({k: 100 * v if k != "p_value" else v for k, v in
                   paired_miou_bootstrap(counts, base, seed=0).items()}
                  if run != ABLATION[0][1] else {})
        rows.append({"variant": label, "run": run, **evals[run][0]["metrics"],
                     "seeds": len(seeds), "miou_seeds": [round(x, 2) for x in seeds],
                     "seed_spread": round(max(seeds) - min(seeds), 2),
                     "vs_base": round(change["diff"], 2) if change else "",
                     "vs_base_ci": f"[{change['lo']:+.2f}, {change['hi']:+.2f}]" if change
                     else "", "vs_base_p": round(change["p_value"], 4) if change else ""})
    cols = ["variant", *METRIC_COLS, "miou_seeds", "seed_spread", "vs_base", "vs_base_ci",
            "vs_base_p"]
    write_table(a.out, "ablation", rows, cols, _config(a),
                "IndoLayout ablation on main/val (Table 6.2), in %",
                ["variant", *METRIC_HEADERS, "mIoU per seed", "seed spread",
                 "mIoU vs base", "95 % CI", "p"], percent=METRIC_COLS,
                notes="Each row adds one component to the base encoder-decoder (no attention, "
                      "no discriminator, no boundary loss); 'all' has the three. Same data and "
                      "schedule; the metric columns are the seed-0 run's. 'mIoU vs base': the "
                      "seed-0 run against the seed-0 base on the same frames, with a paired "
                      "bootstrap over frames (2,000 resamples; frames of one house are "
                      "correlated, so the interval is optimistic); 'seed spread': max - min "
                      "over the seeds trained. Thesis mIoU: 58.34, 58.75, 59.4, 60.51, 63.45."
                      + (f" Not trained yet: {', '.join(missing)}." if missing else ""))
    return rows


def _seed_records(run: str, a: argparse.Namespace) -> list[dict[str, Any]]:
    """The main/val evaluations of ``run`` and of its other seeds (``<run>_seed1``, ...), in
    seed order, each from :func:`run_record`; seeds with neither a checkpoint nor a record
    are skipped (an empty list when the seed-0 run has neither)."""
    recs = []
    for suffix in SEED_SUFFIXES:
        rec = run_record(f"{run}{suffix}", a)
        if rec is None:
            break
        recs.append(rec)
    return recs


def run_record(run: str, a: argparse.Namespace) -> dict[str, Any] | None:
    """The main/val evaluation of training run ``run``, kept as ``<out>/runs/<run>.json``
    (committed: the checkpoints of a machine do not outlive it). A record is evaluated from
    ``<runs>/<run>/best.pt`` when that exists and the record is absent or of another
    checkpoint; without the checkpoint the record stands, checked against the split's
    dataset hash when the split is here. None when there is neither."""
    path = Path(a.out) / "runs" / f"{run}.json"
    rec = json.loads(path.read_text()) if path.exists() else None
    ckpt = Path(a.runs) / run / "best.pt" if a.runs else None
    if ckpt is not None and ckpt.exists() and not (ckpt.parent / "summary.json").exists():
        print(f"note: {run} is still training (no summary.json); its record, if any, is "
              "used", file=sys.stderr)
        ckpt = None
    if ckpt is not None and ckpt.exists():
        if rec is None or rec["sha256_16"] != file_sha256(ckpt)[:16]:
            res = cached_eval(ckpt, "main/val", a)
            rec = {k: res[k] for k in ("metrics", "frame_counts", "sha256_16", "dataset_hash",
                                       "precision", "backend", "model", "split",
                                       "train_steps")}
            rec.update(run=run, provenance=provenance(_config(a, run=run)),
                       train_summary=json.loads((ckpt.parent / "summary.json").read_text()))
            write_atomic(path, json.dumps(rec, default=str) + "\n")
        return rec
    if rec is not None and (Path(a.data) / "main" / "val" / "manifest.json").exists():
        here = dataset_hash(IndoSceneDataset(a.data, "main/val"))
        if here != rec["dataset_hash"]:
            raise ValueError(f"{path} was evaluated on main/val {rec['dataset_hash']}, the "
                             f"split here is {here}; regenerate the split with the "
                             "committed generator or retrain the run")
    return rec


def amodal(a: argparse.Namespace) -> list[dict[str, Any]]:
    rows = []
    for split in a.splits:
        for name in a.models:
            res = cached_eval(checkpoint_for(name, a), split, a)
            rows.append({"split": split, "model": LABELS.get(name, name), **res["amodal"]})
    cols = ["visible_accuracy", "hidden_accuracy", "visible_iou_mean", "hidden_iou_mean",
            "hidden_share"]
    write_table(a.out, "amodal", rows, ["split", "model", *cols], _config(a, splits=a.splits),
                "Amodal analysis: labelled cells that depth sees vs those it does not, in %",
                ["split", "model", "acc visible", "acc hidden", "mIoU visible", "mIoU hidden",
                 "hidden share"], percent=cols,
                notes="'hidden' = labelled in the amodal ground truth but unknown in the "
                      "visible-only (depth projection) label: behind furniture, under tables, "
                      "beyond the depth's reach. A visible-map predictor (ANS) can only guess "
                      "there.")
    return rows


def timing(a: argparse.Namespace) -> list[dict[str, Any]]:
    rows = timing_rows(list(a.models), a.sizes, a.repeats)
    by = {(r["model"], r["input"], r["mode"]): r for r in rows}
    notes = []
    for size in a.sizes:
        for mode in ("fp32", "bf16"):
            i, o = by.get(("indolayout", size, mode)), by.get(("occant", size, mode))
            if i and o:
                notes.append(f"{size} px {mode}: IndoLayout runs at {i['fps'] / o['fps']:.2f}x "
                             "OccAnt RGB's frames per second")
    write_table(a.out, "timing", rows, ["model", "params_m", "input", "mode", "median_ms", "fps"],
                _config(a, sizes=a.sizes, repeats=a.repeats),
                "Parameters and frames per second, batch 1, measured side by side (Table 6.4)",
                ["model", "params (M)", "input px", "mode", "median ms", "FPS"],
                notes="; ".join(notes) + ". Rounds interleave the models so machine noise hits "
                      "them alike. Output 3 x 128 x 128 (or 2 x 128 x 128). Thesis (GTX 1080 Ti, "
                      "512 px): IndoLayout 14.35 M params, 61.02 FPS; OccAnt RGB 19.86 M, "
                      "33.1 FPS.")
    return rows


def qualitative(a: argparse.Namespace) -> Path:
    ckpts = {name: checkpoint_for(name, a) for name in a.models}
    path = qualitative_grid(ckpts, a.data, "main/val", Path(a.out) / "qualitative.png",
                            num=a.num, labels=LABELS)
    write_json(Path(a.out) / "qualitative.json", {"checkpoints": {k: str(v) for k, v in
                                                                 ckpts.items()},
                                                 **_config(a, num=a.num)})
    return path


TABLES = {"comparison": comparison, "ablation": ablation, "amodal": amodal, "timing": timing,
          "qualitative": qualitative}


def available_models(a: argparse.Namespace) -> list[str]:
    """The table's models that have weights (--checkpoint, else DIR/<name>/best.pt with
    --runs, else shipped); a note names the others. Raises when none has."""
    from indolayout.weights import read_manifest

    explicit = {kv.split("=", 1)[0] for kv in a.checkpoint}
    have = [m for m in MODELS if m in explicit or (
        (Path(a.runs) / m / "best.pt").exists() if a.runs else m in read_manifest())]
    missing = [m for m in MODELS if m not in have]
    if missing:
        print(f"note: no weights for {', '.join(missing)}; left out of the tables (train them, "
              "or pass --checkpoint NAME=PATH)", file=sys.stderr)
    return have


def parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--table", action="append", choices=[*TABLES, "all"], default=None)
    p.add_argument("--data", default="data/indoscene")
    p.add_argument("--out", default="results/layout")
    p.add_argument("--runs", default=None, help="use DIR/<name>/best.pt instead of shipped weights")
    p.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH")
    p.add_argument("--models", default=None,
                   help=f"comma-separated (default: those of {','.join(MODELS)} with weights: "
                        "shipped, --checkpoint or --runs)")
    p.add_argument("--splits", default=",".join(VAL_SPLITS))
    p.add_argument("--max-samples", type=int, default=None, help="cap per split (spread evenly)")
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--precision", default="bf16", choices=["bf16", "fp32", "auto"],
                   help="evaluation autocast: bf16 (every committed table), fp32, or auto (bf16 "
                        "only on a CPU with native bf16; emulated bf16 is many times slower)")
    p.add_argument("--backend", default="torch", choices=["torch", "onnxruntime"],
                   help="engine of the evaluations: torch, or onnxruntime (fp32: --precision "
                        "does not apply)")
    p.add_argument("--sizes", default="128,512", help="timing input sizes")
    p.add_argument("--repeats", type=int, default=30, help="timing rounds")
    p.add_argument("--num", type=int, default=6, help="qualitative samples")
    a = p.parse_args(argv)
    a.models = a.models.split(",") if a.models else available_models(a)
    a.splits = a.splits.split(",")
    a.sizes = [int(s) for s in a.sizes.split(",")]
    a.precision = resolve_precision(a.precision)  # "auto" -> what this machine runs
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse(argv)
    if not a.models:
        print(f"error: none of {', '.join(MODELS)} has weights here (shipped, --runs DIR or "
              "--checkpoint NAME=PATH); train them with `python -m experiments.train_suite`",
              file=sys.stderr)
        return 2
    tables = a.table or ["all"]
    if "all" in tables:
        tables = list(TABLES)
    for name in tables:
        try:
            out = TABLES[name](a)
        except (FileNotFoundError, KeyError, ValueError) as e:
            print(f"error in table {name}: {e}", file=sys.stderr)
            return 2
        print(f"{name}: written under {a.out}" + (f" ({out})" if isinstance(out, Path) else ""))
        md = Path(a.out) / f"{name}.md"
        if md.exists():
            print(md.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
