"""Training, resuming, shipping and the table commands, end to end on the toy dataset."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import torch
from PIL import Image

from indolayout.checkpoints import CheckpointError, load_checkpoint
from indolayout.inference import check_rgb, logits_to_classes, logits_to_probs, predict
from indolayout.models.registry import MODELS
from indolayout.train import Trainer, get_train_config, lr_factor, train
from indolayout.weights import load_mapper, resolve_checkpoint, ship, shipped_path

#: every model experiments.train_mapper trains, from the registry
LAYOUT_MODELS = [n for n, s in MODELS.items() if s.trainer == "experiments.train_mapper"]


def _cfg(root: Path, **kw):
    return get_train_config("tiny", data_root=str(root), **kw)


class TinyRuns:
    """A folder of tiny runs (4 steps each), one per model, each trained on first use:
    ``runs / "ans"`` trains ans once and returns its folder; other names are plain paths."""

    def __init__(self, root: Path, out: Path) -> None:
        self.root, self.out = root, out

    def __truediv__(self, name: str) -> Path:
        path = self.out / name
        if name in LAYOUT_MODELS and not (path / "best.pt").exists():
            train(_cfg(self.root, model=name), path, progress=False)
        return path

    def __fspath__(self) -> str:
        return str(self.out)

    __str__ = __fspath__


@pytest.fixture(scope="module")
def runs(toy_layout_root, tmp_path_factory) -> TinyRuns:
    return TinyRuns(toy_layout_root, tmp_path_factory.mktemp("runs"))


@pytest.mark.slow
def test_runs_write_logs_checkpoints_and_summary(runs, toy_layout_root):
    from indolayout.data.dataset import IndoSceneDataset
    from indolayout.evaluate import evaluate_model
    from indolayout.objectives import target_key
    from indolayout.precision import resolve_precision

    for name in LAYOUT_MODELS:
        d = runs / name
        for f in ("last.pt", "best.pt", "config.json", "summary.json", "log_train.csv",
                  "log_val.csv"):
            assert (d / f).exists(), (name, f)
        assert any((d / "tb").iterdir())
        val = list(csv.DictReader((d / "log_val.csv").open()))
        assert {r["kind"] for r in val} == {"val"}
        train_rows = list(csv.DictReader((d / "log_train.csv").open()))
        assert len(train_rows) == 4 and all(float(r["total"]) > 0 for r in train_rows)
        summary = json.loads((d / "summary.json").read_text())
        assert summary["steps"] == 4 and summary["code_version"]
        model, blob = load_checkpoint(d / "best.pt", expect=name)
        assert blob["meta"]["train_config"]["model"] == name
        assert len(blob["meta"]["dataset_hash"]) == 16
        # best.pt is the model of the best logged validation: re-scoring it from the file
        # on the same val samples gives the logged number
        cfg = _cfg(toy_layout_root, model=name)
        best = max(val, key=lambda r: float(r["iou_mean"]))
        again = evaluate_model(name, model, IndoSceneDataset(toy_layout_root, cfg.val_split),
                               target=target_key(name), max_samples=cfg.val_samples,
                               bf16=resolve_precision(cfg.precision, "cpu") == "bf16")
        assert again["metrics"]["iou_mean"] == pytest.approx(float(best["iou_mean"]), abs=2e-3)
        assert int(best["step"]) == blob["meta"]["state"]["best_step"]


@pytest.mark.slow
def test_interrupted_run_resumes_exactly(toy_layout_root, tmp_path):
    cfg = _cfg(toy_layout_root, max_steps=4)
    train(cfg, tmp_path / "full", progress=False)
    trainer = Trainer(cfg, tmp_path / "part", progress=False)
    step = trainer._train_step

    def interrupt_after_two(batch):
        out = step(batch)
        if trainer.state.step == 1:  # the step being taken is the 2nd
            trainer._on_interrupt()
        return out

    trainer._train_step = interrupt_after_two
    with pytest.raises(KeyboardInterrupt, match="rerun the command to resume"):
        trainer.run()
    assert not (tmp_path / "part" / "summary.json").exists()
    assert load_checkpoint(tmp_path / "part" / "last.pt")[1]["meta"]["state"]["step"] == 2
    train(cfg, tmp_path / "part", progress=False)  # resumes at step 2
    a, _ = load_checkpoint(tmp_path / "full" / "last.pt")
    b, _ = load_checkpoint(tmp_path / "part" / "last.pt")
    for (k, x), y in zip(a.state_dict().items(), b.state_dict().values(), strict=False):
        assert torch.allclose(x.float(), y.float(), atol=1e-6), k


def test_resume_with_another_config_is_refused(toy_layout_root, tmp_path):
    train(_cfg(toy_layout_root, max_steps=1), tmp_path / "r", progress=False)
    with pytest.raises(ValueError, match="different config"):
        train(_cfg(toy_layout_root, max_steps=2, lr=1e-2), tmp_path / "r", progress=False)


def test_bad_configs_are_named(toy_layout_root, tmp_path):
    with pytest.raises(ValueError, match="valid models"):
        _cfg(toy_layout_root, model="unet")
    with pytest.raises(ValueError, match="indolayout only"):
        _cfg(toy_layout_root, model="ans", attention=False)
    with pytest.raises(ValueError, match="valid presets"):
        get_train_config("huge")
    with pytest.raises(ValueError, match="fewer than one batch"):
        train(_cfg(toy_layout_root, batch_size=1000), tmp_path / "x", progress=False)
    with pytest.raises(ValueError, match="does not exist; generate it"):
        train(_cfg(tmp_path / "empty"), tmp_path / "y", progress=False)


def test_ablation_switches_change_the_model_and_losses(toy_layout_root, tmp_path):
    train(_cfg(toy_layout_root, attention=False, discriminator=False, boundary=False, max_steps=2),
          tmp_path / "base", progress=False)
    model, blob = load_checkpoint(tmp_path / "base" / "best.pt")
    assert model.transformer is None and blob["config"]["attention"] is False
    rows = list(csv.DictReader((tmp_path / "base" / "log_train.csv").open()))
    assert all(float(r["boundary"]) == 0 and float(r["gen"]) == 0 for r in rows)
    assert "disc" not in rows[0]


def test_learning_rate_schedule():
    assert lr_factor(0, 100, 10) == pytest.approx(0.1)
    assert lr_factor(10, 100, 10) == pytest.approx(1.0)
    assert lr_factor(100, 100, 10) == pytest.approx(0.05)
    assert lr_factor(55, 100, 10) == pytest.approx(0.05 + 0.95 * 0.5)


def test_ship_and_load_mapper(runs, tmp_path):
    entry = ship(runs / "indolayout" / "best.pt", "indolayout", "cmd", {"x": 1}, folder=tmp_path)
    assert entry["sha256"] and entry["command"] == "cmd"
    model = load_mapper("indolayout", folder=tmp_path)
    ref, _ = load_checkpoint(runs / "indolayout" / "best.pt")
    x = torch.rand(1, 3, 128, 128)
    with torch.no_grad():
        assert torch.allclose(model(x), ref(x), atol=5e-2)
    with pytest.raises(KeyError, match="no shipped weights named 'ans'"):
        load_mapper("ans", folder=tmp_path)
    path = shipped_path("indolayout", tmp_path)
    path.write_bytes(path.read_bytes()[:-10] + b"0123456789")
    with pytest.raises(CheckpointError, match="sha256"):
        load_mapper("indolayout", folder=tmp_path)
    with pytest.raises(CheckpointError, match="holds a 'ans' model"):
        resolve_checkpoint(runs / "ans" / "best.pt", expect="indolayout")


def test_probabilities_and_classes_agree_for_two_channel_models():
    logits = torch.randn(2, 2, 8, 8) * 3
    probs = logits_to_probs("ans", logits)
    assert torch.allclose(probs.sum(1), torch.ones(2, 8, 8), atol=1e-6)
    classes = logits_to_classes("ans", logits)
    p = torch.sigmoid(logits)
    expect = torch.where(p[:, 1] > 0.5, torch.where(p[:, 0] > 0.5, 1, 2), 0)
    assert torch.equal(classes, expect)


def test_bad_images_are_named(runs):
    model, _ = load_checkpoint(runs / "indolayout" / "best.pt")
    with pytest.raises(ValueError, match="divide uint8"):
        predict("indolayout", model, torch.full((1, 3, 128, 128), 255.0))
    with pytest.raises(ValueError, match="dtype"):
        check_rgb(torch.zeros(1, 3, 128, 128, dtype=torch.uint8), 128)
    with pytest.raises(ValueError, match="resize"):
        predict("indolayout", model, torch.rand(1, 3, 64, 64))
    model_d, _ = load_checkpoint(runs / "occant_rgbd" / "best.pt")
    with pytest.raises(ValueError, match="depth projection"):
        predict("occant_rgbd", model_d, torch.rand(1, 3, 128, 128))


@pytest.mark.slow
def test_table_commands_smoke(runs, toy_layout_root, tmp_path):
    from experiments import layout_tables
    from experiments.train_suite import SUITES

    for name in LAYOUT_MODELS:
        assert (runs / name / "best.pt").exists()  # trains the tiny run first
    for run, over in SUITES["ablation"].items():  # tiny ablation runs beside the models
        if run == "indolayout":  # the "all" row: the models' run, trained by the fixture
            continue
        train(_cfg(toy_layout_root, max_steps=1, **over), runs / run, progress=False)
    out = tmp_path / "tables"
    # fp32: emulated bf16 made this test run for more than 35 min on an AMD EPYC (no avx512)
    args = ["--data", str(toy_layout_root), "--runs", str(runs), "--out", str(out),
            "--precision", "fp32", "--sizes", "128", "--repeats", "2", "--num", "2"]
    for table in ("comparison", "ablation", "amodal", "timing", "qualitative"):
        assert layout_tables.main(["--table", table, *args]) == 0, table
    for name in ("comparison", "ablation", "amodal", "timing"):
        for ext in ("md", "csv", "json"):
            assert (out / f"{name}.{ext}").exists(), (name, ext)
    comp = json.loads((out / "comparison.json").read_text())
    assert len(comp["rows"]) == 4 * 5 and comp["config"]["splits"][0] == "main/val"
    assert comp["config"]["precision"] == "fp32"
    # each row is the checkpoint's own score on that split, recomputed here from the file
    from indolayout.data.dataset import IndoSceneDataset
    from indolayout.evaluate import evaluate_model
    from indolayout.objectives import target_key

    row = next(r for r in comp["rows"] if r["key"] == "ans" and r["split"] == "nav/val")
    ans, _ = load_checkpoint(comp["config"]["checkpoints"]["ans"], expect="ans")
    again = evaluate_model("ans", ans, IndoSceneDataset(toy_layout_root, "nav/val"),
                           target=target_key("ans"), max_samples=comp["config"]["max_samples"],
                           bf16=False)
    assert row["iou_mean"] == pytest.approx(again["metrics"]["iou_mean"], abs=2e-3)
    timing = json.loads((out / "timing.json").read_text())["rows"]
    assert {r["model"] for r in timing} == set(LAYOUT_MODELS)
    colours = Image.open(out / "qualitative.png").convert("RGB").getcolors(1 << 20)
    assert colours is None or len(colours) >= 32  # a drawn figure, not a blank
    assert len(list((out / "cache").glob("*.json"))) == 4 * 5 + 4  # models x splits + ablation
    assert layout_tables.main(["--table", "comparison", *args[:-6], "--runs",
                               str(tmp_path / "none")]) == 2
    _ablation_records_outlive_checkpoints(layout_tables, args, out, tmp_path)


def _ablation_records_outlive_checkpoints(layout_tables, args, out, tmp_path):
    """Table 6.2 rebuilds from the committed per-run records without any checkpoint, leaves
    out (and names) a run with neither, and refuses a record of another main/val."""
    rows = json.loads((out / "ablation.json").read_text())["rows"]
    assert sorted(p.stem for p in (out / "runs").glob("*.json")) == sorted(
        r["run"] for r in rows)
    gone = [*args[:-6], "--runs", str(tmp_path / "none"), "--models", "indolayout"]
    again = tmp_path / "again"
    (again / "runs").mkdir(parents=True)
    for rec in (out / "runs").glob("*.json"):
        if rec.stem != "ablation_boundary":
            (again / "runs" / rec.name).write_text(rec.read_text())
    gone[gone.index("--out") + 1] = str(again)
    assert layout_tables.main(["--table", "ablation", *gone]) == 0
    rebuilt = json.loads((again / "ablation.json").read_text())["rows"]
    assert [r["run"] for r in rebuilt] == [r["run"] for r in rows if
                                           r["run"] != "ablation_boundary"]
    for new, old in zip(rebuilt, [r for r in rows if r["run"] != "ablation_boundary"],
                        strict=True):
        assert (new["iou_mean"], new["vs_base"]) == (old["iou_mean"], old["vs_base"])
    assert "Not trained yet: ablation_boundary" in (again / "ablation.md").read_text()
    rec_path = again / "runs" / "ablation_attention.json"
    rec = json.loads(rec_path.read_text())
    rec_path.write_text(json.dumps({**rec, "dataset_hash": "0" * 16}))
    assert layout_tables.main(["--table", "ablation", *gone]) == 2


@pytest.mark.slow
def test_torchrun_ddp_two_processes(toy_layout_root, tmp_path):
    """Two CPU processes (Gloo): each rank takes half of every epoch; rank 0 writes."""
    import os
    import subprocess
    import sys

    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "experiments.train_mapper", "--preset", "tiny", "--data", str(toy_layout_root),
           "--out", str(out), "--no-progress"]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300,
                         cwd=Path(__file__).resolve().parents[1])
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["world_size"] == 2 and summary["rank"] == 0
    assert summary["steps"] == 16 // (4 * 2)  # 16 toy samples, batch 4 per rank, 1 epoch
    assert res.stdout.count("done:") == 1


def test_fine_tune_starts_from_the_checkpoint_weights(runs, toy_layout_root, tmp_path):
    src = runs / "ans" / "last.pt"
    start, _ = load_checkpoint(src)
    trainer = Trainer(_cfg(toy_layout_root, model="ans", init_from=str(src), max_steps=1),
                      tmp_path / "ft", progress=False)
    for (k, x), y in zip(start.state_dict().items(), trainer.model.state_dict().values(),
                         strict=False):
        assert torch.equal(x.float(), y.float()), k
    fresh = Trainer(_cfg(toy_layout_root, model="ans", max_steps=1), tmp_path / "fresh",
                    progress=False)
    assert any(not torch.equal(x, y) for x, y in zip(start.state_dict().values(),
                                                      fresh.model.state_dict().values(),
                                                      strict=False))
    with pytest.raises(ValueError, match="holds a 'ans' model"):
        Trainer(_cfg(toy_layout_root, model="occant", init_from=str(src)), tmp_path / "x",
                progress=False)
    with pytest.raises(ValueError, match="pass the same options"):
        Trainer(_cfg(toy_layout_root, model="ans", init_from=str(src),
                     encoder="efficientnet_lite0"), tmp_path / "y", progress=False)


def test_fine_tune_trains_in_train_mode(runs, toy_layout_root, tmp_path):
    """A checkpoint loads in eval mode; fine-tuning must still update batch-norm statistics
    (frozen statistics under changing weights made a fine-tune collapse)."""
    src = runs / "ans" / "last.pt"
    trainer = Trainer(_cfg(toy_layout_root, model="ans", init_from=str(src), max_steps=2),
                      tmp_path / "ft", progress=False)
    assert trainer.model.training
    bn = next(k for k in trainer.model.state_dict() if k.endswith("running_mean"))
    before = trainer.model.state_dict()[bn].clone()
    trainer.run()
    assert not torch.equal(trainer.model.state_dict()[bn], before)


def test_train_mapper_cli_passes_every_flag_to_the_config(runs, toy_layout_root, tmp_path):
    """Each typed flag of the CLI reaches the run's config (``--init-from`` was once
    parsed and then dropped, so a 'fine-tune' started from scratch)."""
    from experiments import train_mapper

    src = runs / "ans" / "last.pt"
    out = tmp_path / "cli"
    assert train_mapper.main(["--model", "ans", "--preset", "tiny", "--data",
                              str(toy_layout_root), "--out", str(out), "--init-from", str(src),
                              "--max-steps", "1", "--lr", "0.0002", "--no-progress"]) == 0
    cfg = json.loads((out / "config.json").read_text())["train_config"]
    assert cfg["init_from"] == str(src) and cfg["max_steps"] == 1 and cfg["lr"] == 2e-4


def test_ablation_seeds_suite_configs(monkeypatch, tmp_path):
    """Seven runs; the second seeds are the base and the full model; --attention-init only
    reaches the runs that have attention; the shared options reach every run."""
    from experiments import train_suite

    seen = {}
    monkeypatch.setattr(train_suite, "train",
                        lambda cfg, out: seen.setdefault(Path(out).name, cfg) and "ok")
    assert train_suite.main(["--suite", "ablation_seeds", "--runs", str(tmp_path),
                             "--attention-init", "zero", "--val-split", "main/select",
                             "--token-grid", "8", "--epochs", "3"]) == 0
    assert sorted(seen) == sorted(["ablation_base", "ablation_boundary", "ablation_discriminator",
                                   "ablation_attention", "indolayout", "ablation_base_seed1",
                                   "indolayout_seed1"])
    assert {k: c.seed for k, c in seen.items() if c.seed} == {"ablation_base_seed1": 1,
                                                             "indolayout_seed1": 1}
    with_attention = {k for k, c in seen.items() if c.attention}
    assert with_attention == {"ablation_attention", "indolayout", "indolayout_seed1"}
    assert all((c.attention_init == "zero") == c.attention for c in seen.values())
    assert all(c.val_split == "main/select" and c.token_grid == 8 and c.epochs == 3
               for c in seen.values())
