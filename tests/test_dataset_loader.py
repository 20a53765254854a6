"""The IndoScene loader, augmentation, statistics and pictures on a hand-built dataset.

The dataset is written here by hand in the on-disk format (it does not use the generator):
2 houses x 3 frames of 64 x 64 RGB. Frame ``k`` of a house has, in both labels, rows 0-63
unknown and rows 64-127 free except columns ``0 .. 9 + k`` occupied; the visible label is
additionally unknown in rows 64-95 (the amodal part).
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from indolayout.data.dataset import (
    AugmentParams,
    CorruptSampleError,
    DatasetIntegrityError,
    IndoSceneDataset,
    make_loader,
)
from indolayout.data.stats import dataset_stats, sample_grid
from pointnav_env.conventions import FREE, OCCUPIED, UNKNOWN

SIZE = 64
HOUSES = (7, 9)
FRAMES = 3
NO_JITTER = dict(brightness=0.0, contrast=0.0, saturation=0.0, hue=0.0)


def _occ_width(k: int) -> int:
    return 10 + k


def _labels(k: int) -> tuple[np.ndarray, np.ndarray]:
    layout = np.full((128, 128), UNKNOWN, np.uint8)
    layout[64:] = FREE
    layout[64:, :_occ_width(k)] = OCCUPIED
    visible = layout.copy()
    visible[64:96] = UNKNOWN
    return layout, visible


def _rgb(k: int, seed: int) -> np.ndarray:
    """RGB (not BGR): R grows with the column, G with the row, B encodes house and frame."""
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    return np.stack([x * 4, y * 4, np.full_like(x, 100 + 10 * k + seed % 7)], -1).astype(np.uint8)


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def write_house(split: Path, seed: int, finished: bool = True) -> Path:
    d = split / f"house_{seed}"
    for sub in ("rgb", "depth", "layout", "visible"):
        (d / sub).mkdir(parents=True, exist_ok=True)
    rows = []
    for k in range(FRAMES):
        name = f"{k:06d}.png"
        assert cv2.imwrite(str(d / "rgb" / name), cv2.cvtColor(_rgb(k, seed), cv2.COLOR_RGB2BGR))
        depth = (1000 + 10 * np.arange(SIZE)[None].repeat(SIZE, 0)).astype(np.uint16)
        assert cv2.imwrite(str(d / "depth" / name), depth)
        layout, visible = _labels(k)
        assert cv2.imwrite(str(d / "layout" / name), layout * 127)
        assert cv2.imwrite(str(d / "visible" / name), visible * 127)
        rows.append({"frame": k, "x": 1.0 + k, "y": -2.0, "yaw": 0.5 * k, "step": k})
    (d / "poses.json").write_text(json.dumps({"frames": rows}))
    if finished:
        files = sorted(p for p in d.rglob("*") if p.is_file())
        house = {"scene_id": f"house_{seed}", "seed": seed, "split": "toy/train",
                 "num_frames": FRAMES, "filter": {}, "coverage": 0.5, "licenses": [],
                 "sha256": {str(p.relative_to(d)): _sha(p) for p in files}}
        (d / "house.json").write_text(json.dumps(house))
    return d


@pytest.fixture()
def root(tmp_path: Path) -> Path:
    split = tmp_path / "toy" / "train"
    for s in HOUSES:
        write_house(split, s)
    manifest = {"format": "indoscene-v1", "split": "toy/train", "config": {}, "provenance": {},
                "houses": {f"house_{s}": {"num_frames": FRAMES, "sha256_house_json":
                                          _sha(split / f"house_{s}" / "house.json")}
                           for s in HOUSES},
                "totals": {"houses": 2, "frames": 6}}
    (split / "manifest.json").write_text(json.dumps(manifest))
    return tmp_path


def test_items_have_documented_shapes_dtypes_and_ranges(root: Path) -> None:
    ds = IndoSceneDataset(root, with_depth=True)
    assert len(ds) == len(HOUSES) * FRAMES
    item = ds[4]
    assert item["rgb"].shape == (3, SIZE, SIZE) and item["rgb"].dtype == torch.float32
    assert 0.0 <= item["rgb"].min() and item["rgb"].max() <= 1.0
    assert item["layout"].shape == (128, 128) and item["layout"].dtype == torch.int64
    assert item["visible"].shape == (128, 128) and item["visible"].dtype == torch.int64
    assert item["depth"].shape == (1, SIZE, SIZE) and item["depth"].dtype == torch.float32
    assert item["depth"][0, 0, 5].item() == pytest.approx(1.05)
    assert item["pose"].dtype == torch.float32
    assert item["pose"].tolist() == pytest.approx([2.0, -2.0, 0.5])
    assert (item["house"], item["split"], item["frame"]) == ("house_9", "toy/train", 1)
    # RGB comes back as RGB, not BGR
    np.testing.assert_allclose(item["rgb"].permute(1, 2, 0).numpy() * 255, _rgb(1, 9), atol=1e-3)

    small = IndoSceneDataset(root / "toy" / "train", image_size=32, with_depth=True,
                             with_visible=False)
    it = small[0]
    assert it["rgb"].shape == (3, 32, 32) and it["depth"].shape == (1, 32, 32)
    assert it["layout"].shape == (128, 128) and "visible" not in it
    # split narrowing
    assert len(IndoSceneDataset(root, "toy")) == len(IndoSceneDataset(root, "toy/train")) == 6


def test_labels_decode_exactly_to_classes(root: Path) -> None:
    ds = IndoSceneDataset(root)
    for i in range(len(ds)):
        item = ds[i]
        layout, visible = _labels(item["frame"])
        assert torch.equal(item["layout"], torch.from_numpy(layout.astype(np.int64)))
        assert torch.equal(item["visible"], torch.from_numpy(visible.astype(np.int64)))


def test_flip_mirrors_image_and_labels_consistently(root: Path) -> None:
    plain = IndoSceneDataset(root, with_depth=True)
    flip = IndoSceneDataset(root, with_depth=True, augment=True,
                            augment_params=AugmentParams(flip_prob=1.0, **NO_JITTER))
    a, b = plain[2], flip[2]
    assert b["flipped"].item() and not a["flipped"].item()
    assert torch.equal(b["rgb"], a["rgb"].flip(-1))
    assert torch.equal(b["depth"], a["depth"].flip(-1))
    # the occupied cells (columns 0 .. w-1 on the left) move to mirrored columns on the right
    w = _occ_width(2)
    occ_cols = torch.nonzero((b["layout"] == OCCUPIED).any(0)).flatten().tolist()
    assert occ_cols == list(range(128 - w, 128))
    assert torch.equal(b["layout"], a["layout"].flip(-1))
    assert torch.equal(b["visible"], a["visible"].flip(-1))
    # R channel increased with the column; after the flip it decreases
    assert b["rgb"][0, 0, 0] > b["rgb"][0, 0, -1]


def test_colour_jitter_changes_rgb_only(root: Path) -> None:
    plain = IndoSceneDataset(root)
    jit = IndoSceneDataset(root, augment=True, augment_params=AugmentParams(
        flip_prob=0.0, brightness=0.4, contrast=0.4, saturation=0.4, hue=0.05))
    changed = 0
    for i in range(len(plain)):
        a, b = plain[i], jit[i]
        assert not b["flipped"].item()
        assert torch.equal(a["layout"], b["layout"]) and torch.equal(a["visible"], b["visible"])
        assert 0.0 <= b["rgb"].min() and b["rgb"].max() <= 1.0
        changed += int((a["rgb"] - b["rgb"]).abs().max() > 0.01)
    assert changed == len(plain)


def test_augmentation_is_deterministic_in_seed_index_and_epoch(root: Path) -> None:
    def draw(seed: int, epoch: int) -> list[torch.Tensor]:
        ds = IndoSceneDataset(root, augment=True, seed=seed)
        ds.set_epoch(epoch)
        return [ds[i]["rgb"] for i in range(len(ds))]

    first, again = draw(0, 0), draw(0, 0)
    assert all(torch.equal(x, y) for x, y in zip(first, again, strict=False))
    assert not all(torch.equal(x, y) for x, y in zip(first, draw(1, 0), strict=False))
    assert not all(torch.equal(x, y) for x, y in zip(first, draw(0, 1), strict=False))


def test_truncated_png_raises_corrupt_sample_error_naming_the_file(root: Path) -> None:
    path = root / "toy" / "train" / "house_7" / "rgb" / "000001.png"
    path.write_bytes(path.read_bytes()[:60])
    ds = IndoSceneDataset(root)
    ds[0]  # other samples still load
    with pytest.raises(CorruptSampleError, match="house_7/rgb/000001.png"):
        ds[1]


def test_bad_label_values_raise(root: Path) -> None:
    path = root / "toy" / "train" / "house_9" / "layout" / "000000.png"
    cv2.imwrite(str(path), np.full((128, 128), 5, np.uint8))
    with pytest.raises(CorruptSampleError, match="house_9/layout/000000.png"):
        IndoSceneDataset(root)[3]
    cv2.imwrite(str(path), np.zeros((64, 128), np.uint8))
    with pytest.raises(CorruptSampleError, match="expected an 8-bit 128 x 128"):
        IndoSceneDataset(root)[3]


def test_corrupt_poses_or_manifest_name_the_file(root: Path) -> None:
    poses = root / "toy" / "train" / "house_9" / "poses.json"
    poses.write_text('{"frames": [')
    with pytest.raises(CorruptSampleError, match="house_9/poses.json: cannot read JSON"):
        IndoSceneDataset(root)
    poses.write_text('{"rows": []}')
    with pytest.raises(CorruptSampleError, match="house_9/poses.json: no 'frames' list"):
        IndoSceneDataset(root)
    manifest = root / "toy" / "train" / "manifest.json"
    manifest.write_text(json.dumps({"format": "indoscene-v0"}))
    with pytest.raises(ValueError, match="format 'indoscene-v0'.*regenerate the dataset"):
        IndoSceneDataset(root)


def test_unfinished_house_and_tmp_folders_are_ignored(root: Path) -> None:
    split = root / "toy" / "train"
    write_house(split, 11, finished=False)
    write_house(split, 13).rename(split / "house_13.tmp")
    with pytest.warns(UserWarning, match="house_11"):
        ds = IndoSceneDataset(root)
    assert len(ds) == 6 and sorted(h.name for h in ds.houses) == ["house_7", "house_9"]


def test_empty_root_or_no_finished_house_is_a_value_error(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="make_dataset"):
        IndoSceneDataset(tmp_path / "empty")
    with pytest.raises(ValueError, match="does not exist"):
        IndoSceneDataset(tmp_path / "nowhere")
    write_house(tmp_path / "only" / "train", 3, finished=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match="no finished house.*make_dataset"):
            IndoSceneDataset(tmp_path / "only")


def test_verify_reports_every_modified_file(root: Path) -> None:
    IndoSceneDataset(root, verify=True)  # clean
    h = root / "toy" / "train" / "house_9"
    bad = [h / "rgb" / "000002.png", h / "visible" / "000000.png"]
    for p in bad:
        p.write_bytes(p.read_bytes() + b"\0")
    (h / "depth" / "000001.png").unlink()
    (h / "rgb" / "stray.png").write_bytes(b"x")
    with pytest.raises(DatasetIntegrityError) as err:
        IndoSceneDataset(root, verify=True)
    msg = str(err.value)
    assert "4 file(s)" in msg and "rgb/stray.png: not listed in house.json" in msg
    for p in bad:
        assert f"{p}: sha256 mismatch" in msg
    assert "depth/000001.png: missing" in msg


def test_stats_match_hand_computed_fractions(root: Path, tmp_path: Path) -> None:
    (s,) = dataset_stats(root)
    assert (s["samples"], s["houses"], s["split"]) == (6, 2, "toy/train")
    cells = 6 * 128 * 128
    occupied = 2 * 64 * sum(_occ_width(k) for k in range(FRAMES))
    unknown = 6 * 64 * 128
    assert s["layout_fraction"]["unknown"] == pytest.approx(unknown / cells)
    assert s["layout_fraction"]["occupied"] == pytest.approx(occupied / cells)
    assert s["layout_fraction"]["free"] == pytest.approx((cells - unknown - occupied) / cells)
    # labelled layout rows 64-127, of which rows 64-95 are unknown in visible: half amodal
    assert s["amodal_share"] == pytest.approx(0.5)
    assert s["visible_share"] == pytest.approx(0.5)
    assert s["visible_outside_layout"] == 0.0
    assert s["visible_fraction"]["unknown"] == pytest.approx(96 / 128)


def test_sample_grid_png_and_cli_outputs(root: Path, tmp_path: Path) -> None:
    png = sample_grid(IndoSceneDataset(root), tmp_path / "grid.png", num=4)
    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] > 100 and img.shape[1] > 100

    from experiments.dataset_stats import main

    out = tmp_path / "out"
    main(["--root", str(root), "--out", str(out), "--num-samples", "3"])
    stats = json.loads((out / "stats.json").read_text())
    assert stats["splits"][0]["samples"] == 6 and "provenance" in stats
    assert "| toy/train | 2 | 6 |" in (out / "stats.md").read_text()
    assert cv2.imread(str(out / "samples_toy_train.png")) is not None


def _batches(ds: IndoSceneDataset, workers: int, epochs: int = 2) -> list[dict]:
    loader = make_loader(ds, batch_size=4, shuffle=True, workers=workers, seed=3)
    out = []
    for e in range(epochs):
        ds.set_epoch(e)
        out += list(loader)
    return out


def test_loader_batches_do_not_depend_on_workers(root: Path) -> None:
    ds = IndoSceneDataset(root, augment=True, seed=5)
    b0, b2 = _batches(ds, 0), _batches(ds, 2)
    assert len(b0) == len(b2) == 4
    for x, y in zip(b0, b2, strict=False):
        assert x["house"] == y["house"] and torch.equal(x["frame"], y["frame"])
        for k in ("rgb", "layout", "visible", "pose", "flipped"):
            assert torch.equal(x[k], y[k]), k
    # epochs differ in order and augmentation
    assert not torch.equal(b0[0]["rgb"], b0[2]["rgb"]) or not torch.equal(
        b0[0]["frame"], b0[2]["frame"])
