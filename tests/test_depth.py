"""Monocular depth (thesis ch. 4): view-synthesis geometry against an analytic scene, the
losses and metrics against hand computations, the network, training and resuming."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from indolayout.depth.camera import backproject, transform_points, warp
from indolayout.depth.losses import (
    keypoint_patch_mask,
    masked_mean,
    photometric_error,
    planar_superpixels,
    plane_depth,
)
from indolayout.depth.metrics import DepthMetrics
from pointnav_env import se2

HFOV = 90.0
S = 96


def _render_wall(pose: tuple[float, float, float], wall_x: float = 4.0
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(image (3, S, S) in [0, 1], z-depth (1, S, S)) of a camera at ``pose`` (world x, y,
    yaw; height 0) looking at the textured wall x = ``wall_x`` (world), analytically: each
    pixel's ray is intersected with the wall and the texture evaluated there."""
    t = math.tan(math.radians(HFOV) / 2)
    c = (np.arange(S) + 0.5) / S * 2 - 1
    yn, xn = np.meshgrid(c, c, indexing="ij")
    x, y, yaw = pose
    fwd = np.array([math.cos(yaw), math.sin(yaw)])
    left = np.array([-math.sin(yaw), math.cos(yaw)])
    # ray (camera X = xn t, Y = yn t, Z = 1) -> world: forward 1, left -xn t, up -yn t
    dx = fwd[0] + left[0] * (-xn * t)
    z = (wall_x - x) / dx                       # z-depth: the ray's forward coordinate
    wy = y + z * (fwd[1] + left[1] * (-xn * t))
    wz = -yn * t * z
    tex = 0.5 + 0.25 * np.sin(2.1 * wy) * np.cos(1.7 * wz) + 0.2 * np.sin(0.9 * wy + 0.5)
    img = np.stack([tex, 0.8 * tex + 0.1, 1 - 0.7 * tex])
    return img.astype(np.float32), z[None].astype(np.float32)


def test_warping_a_plane_with_its_true_depth_and_pose_reproduces_the_view():
    target_pose, source_pose = (0.0, 0.0, 0.05), (0.4, 0.15, -0.12)   # 0.43 m, 9.7 deg apart
    tgt, depth = _render_wall(target_pose)
    src, _ = _render_wall(source_pose)
    rel = torch.tensor(se2.relative(source_pose, target_pose), dtype=torch.float32)[None]
    t, s, d = (torch.from_numpy(a)[None] for a in (tgt, src, depth))
    warped, valid = warp(s, d, rel, HFOV)
    assert valid.float().mean() > 0.6
    err = masked_mean(photometric_error(warped, t), valid)
    assert float(err) < 0.01
    for wrong in (d * 1.3, d / 1.3, torch.full_like(d, 2.0)):   # a wrong depth costs more
        w2, v2 = warp(s, wrong, rel, HFOV)
        assert float(masked_mean(photometric_error(w2, t), v2 & valid)) > 3 * float(err)
    # no motion: the warp is the identity, whatever the depth
    w0, v0 = warp(t, torch.rand_like(d) + 1, torch.zeros(1, 3), HFOV)
    assert bool(v0.all()) and torch.allclose(w0, t, atol=1e-5)


def test_transform_points_matches_se2():
    pts = torch.tensor([[1.0, -0.3, 2.0], [-0.5, 0.2, 3.5]]).T.reshape(1, 3, 1, 2)
    a_pose, b_pose = (1.0, 2.0, 0.3), (1.5, 1.6, -0.4)
    rel = torch.tensor(se2.relative(b_pose, a_pose), dtype=torch.float32)[None]
    out = transform_points(pts, rel).reshape(3, 2).T.numpy()
    for p, q in zip(pts.reshape(3, 2).T.numpy(), out, strict=False):
        world = se2.from_frame(a_pose, np.array([p[2], -p[0]]))     # camera A -> world
        fwd_b, left_b = se2.to_frame(b_pose, world)
        np.testing.assert_allclose(q, [-left_b, p[1], fwd_b], atol=1e-5)


def test_plane_fit_recovers_a_plane_and_not_a_bump():
    _, depth = _render_wall((0.0, 0.0, 0.3))                         # an oblique wall
    d = torch.from_numpy(depth)[None]
    pts = backproject(d, HFOV)
    rays = pts / pts[:, 2:3]
    labels = torch.zeros(1, S, S, dtype=torch.int64)
    labels[:, :, : S // 2] = 1                                       # two superpixels
    plane, mask = plane_depth(pts, rays, labels)
    assert bool(mask.all())
    torch.testing.assert_close(plane, d, rtol=1e-3, atol=1e-3)
    bumpy = d * (1 + 0.2 * torch.rand_like(d))
    pts2 = backproject(bumpy, HFOV)
    plane2, _ = plane_depth(pts2, pts2 / pts2[:, 2:3], labels)
    assert float((plane2 - bumpy).abs().mean()) > 0.05
    none = torch.full_like(labels, -1)
    assert not bool(plane_depth(pts, rays, none)[1].any())


def test_metrics_match_hand_computation():
    gt = np.array([[[1.0, 2.0, 4.0, 0.0]]])       # the 0 has no reading
    pred = np.array([[[1.1, 3.0, 2.0, 5.0]]])
    m = DepthMetrics(min_depth=0.1, max_depth=10.0)
    m.update(pred, gt)
    r = m.compute()
    ratios = [1.1, 1.5, 2.0]
    assert r["a1"] == pytest.approx(1 / 3)
    assert r["a2"] == pytest.approx(sum(x < 1.5625 for x in ratios) / 3)   # 1.5 < 1.5625
    assert r["a3"] == pytest.approx(2 / 3)                        # 2.0 > 1.25^3 = 1.953
    assert r["abs_rel"] == pytest.approx((0.1 / 1 + 1 / 2 + 2 / 4) / 3)
    assert r["rmse"] == pytest.approx(math.sqrt((0.01 + 1 + 4) / 3))
    s = DepthMetrics(median_scaling=True)
    s.update(pred * 3.0, pred)                     # off by a scale only: perfect after scaling
    rs = s.compute()
    assert rs["a1"] == 1.0 and rs["abs_rel"] == pytest.approx(0, abs=1e-12)
    assert rs["median_scale"] == pytest.approx(1 / 3)
    with pytest.raises(ValueError, match="no valid"):
        DepthMetrics().compute()


def test_keypoints_follow_edges_and_planes_follow_flat_regions():
    img = np.full((64, 64, 3), 40, np.uint8)
    img[:, 32:] = 220                                  # one vertical edge
    keys = keypoint_patch_mask(img)
    cols = np.nonzero(keys)[1]
    assert keys.any() and cols.min() >= 29 and cols.max() <= 34
    assert not keypoint_patch_mask(np.full((64, 64, 3), 90, np.uint8)).any()
    flat = planar_superpixels(np.full((64, 64, 3), 128, np.uint8))
    assert (flat >= 0).all()
    noise = np.random.default_rng(0).integers(0, 255, (64, 64, 3)).astype(np.uint8)
    assert (planar_superpixels(noise) == -1).all()


def test_depth_model_layout_is_the_projection_of_its_depth():
    from indolayout.models import build_model
    from pointnav_env.local_maps import visible_local_map

    m = build_model("depth_rgb").eval()
    rgb = torch.rand(2, 3, 128, 128)
    with torch.no_grad():
        depth = m.predict_depth(rgb)
        logits = m(rgb)
    c = m.config
    assert depth.shape == (2, 1, 128, 128)
    assert float(depth.min()) >= c.min_depth * 0.999 and float(depth.max()) <= c.max_depth * 1.001
    want = visible_local_map(depth[1, 0].numpy(), hfov_deg=c.hfov_deg,
                             camera_height=c.camera_height, max_depth=c.project_max_depth)
    assert logits.shape == (2, 3, 128, 128)
    np.testing.assert_array_equal(logits[1].argmax(0).numpy(), want)


def test_depth_rgb_is_not_trained_by_the_layout_trainer():
    from indolayout.train import TrainConfig

    with pytest.raises(ValueError, match="experiments.train_depth"):
        TrainConfig(model="depth_rgb")


def _toy_config(root, out, mode="self", **kw):
    from indolayout.depth.train import DepthTrainConfig

    base = dict(mode=mode, data_root=str(root), train_split="main/train", val_split="main/val",
                encoder="resnet18", encoder_pretrained=False, batch_size=4, max_steps=3,
                val_every=2, val_frames=4, workers=0, threads=1, min_baseline=0.05, out=str(out))
    return DepthTrainConfig(**{**base, **kw})


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["self", "supervised"])
def test_training_runs_and_ships(toy_layout_root, tmp_path, mode):
    from dataclasses import replace

    from indolayout import weights
    from indolayout.depth.train import train_depth

    cfg = _toy_config(toy_layout_root, tmp_path / mode, mode)
    first = train_depth(cfg, progress=False)
    assert first["steps"] == 3 and (tmp_path / mode / "last.pt").exists()
    # the logged a1 is that of the saved model on the val frames, recomputed here by hand
    from indolayout.checkpoints import load_checkpoint
    from indolayout.depth.pairs import DepthFrames

    model, _ = load_checkpoint(tmp_path / mode / "last.pt")
    frames = DepthFrames(cfg.data_root, cfg.val_split, max_frames=cfg.val_frames)
    hits = pixels = 0
    with torch.no_grad():
        for i in range(len(frames)):
            item = frames[i]
            g = item["depth"].numpy().ravel().astype(np.float64)
            p = model.eval().predict_depth(item["rgb"][None]).numpy().ravel().astype(np.float64)
            keep = (g >= 0.1) & (g <= 10.0)
            p, g = np.clip(p[keep], 0.1, 10.0), g[keep]
            hits += int((np.maximum(p / g, g / p) < 1.25).sum())
            pixels += g.size
    assert first["val_metrics"]["raw"]["a1"] == pytest.approx(hits / pixels, abs=1e-6)
    log = [json.loads(x) for x in (tmp_path / mode / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [1, 2, 3] and all(math.isfinite(r["loss"]) for r in log)
    assert "val" in log[1] and "val" in log[2]
    with pytest.raises(ValueError, match="another config"):
        train_depth(replace(cfg, lr=1.0), progress=False)
    folder = tmp_path / "weights"
    folder.mkdir()
    entry = weights.ship(tmp_path / mode / "last.pt", f"depth_rgb_{mode}", "cmd",
                         {"depth": first["val_metrics"]}, folder=folder)
    assert entry["file"] == f"depth_rgb_{mode}.pt" and entry["megabytes"] > 0
    assert weights.load_mapper(f"depth_rgb_{mode}", folder=folder).config.encoder == "resnet18"
    with pytest.raises(weights.CheckpointError, match="ship it as"):
        weights.ship(tmp_path / mode / "last.pt", "indolayout", "cmd", folder=folder)


@pytest.mark.slow
def test_interrupted_training_resumes_exactly(toy_layout_root, tmp_path, monkeypatch):
    from indolayout.checkpoints import read_checkpoint, unpack_state
    from indolayout.depth import train as depth_train

    whole = depth_train.train_depth(_toy_config(toy_layout_root, tmp_path / "whole",
                                                checkpoint_minutes=0.0), progress=False)
    real, calls = depth_train.self_supervised_loss, []

    def crash_on_third(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt  # killed during step 3, after step 2 was saved
        return real(*args)

    cfg = _toy_config(toy_layout_root, tmp_path / "cut", checkpoint_minutes=0.0)
    monkeypatch.setattr(depth_train, "self_supervised_loss", crash_on_third)
    with pytest.raises(KeyboardInterrupt):
        depth_train.train_depth(cfg, progress=False)
    assert read_checkpoint(tmp_path / "cut" / "last.pt")["extra_state"]["step"] == 2
    monkeypatch.setattr(depth_train, "self_supervised_loss", real)
    resumed = depth_train.train_depth(cfg, progress=False)
    assert resumed["steps"] == whole["steps"] == 3
    steps = [json.loads(x)["step"]
             for x in (tmp_path / "cut" / "log.jsonl").read_text().splitlines()]
    assert steps == [1, 2, 3]  # the crashed step is logged once, by the resumed run
    a = unpack_state(read_checkpoint(tmp_path / "whole" / "last.pt"))
    b = unpack_state(read_checkpoint(tmp_path / "cut" / "last.pt"))
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_empty_split_and_too_few_pairs_are_named(toy_layout_root, tmp_path):
    from indolayout.depth.pairs import FramePairs, PairRules
    from indolayout.depth.train import train_depth

    with pytest.raises(ValueError, match="no frame pairs"):
        FramePairs(toy_layout_root, "main/train", PairRules(min_baseline=5.0))
    with pytest.raises(ValueError, match="fewer than one batch"):
        train_depth(_toy_config(toy_layout_root, tmp_path / "big", batch_size=500),
                    progress=False)


def test_depth_table_defaults_to_the_shipped_networks(monkeypatch, capsys):
    from experiments import depth_table
    from indolayout import weights

    monkeypatch.setattr(weights, "read_manifest", lambda: {"depth_rgb": {}})
    assert depth_table.shipped_defaults() == ["self-supervised=depth_rgb"]
    assert "depth_rgb_supervised is not shipped" in capsys.readouterr().err
