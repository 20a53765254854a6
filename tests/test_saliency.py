"""GradCAM, attention and surface masks of indolayout.saliency against hand computations, and
the experiments.saliency command on the toy dataset."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from pointnav_env.conventions import (
    CAMERA_HEIGHT,
    FREE,
    HFOV_DEG,
    LOCAL_MAP_RESOLUTION,
    OCCUPIED,
)

TAN = math.tan(math.radians(HFOV_DEG / 2))


def _pixel_slope(k: int) -> float:
    """left/depth of column k (or up/depth of row k) of a 128-px level pinhole camera."""
    return (64 - (k + 0.5)) / 64 * TAN


def test_pixel_cells_of_a_wall_straight_ahead_lie_on_one_row():
    from pointnav_env.local_maps import pixel_cells

    d = 1.0  # z-depth of a wall facing the camera
    depth = np.full((128, 128), d, np.float32)
    depth[0, 0] = 0.0
    row, col, height, hit = pixel_cells(depth)
    assert not hit[0, 0] and hit.sum() == 128 * 128 - 1
    assert (row[hit] == math.floor(128 - d / LOCAL_MAP_RESOLUTION)).all()
    for k in (0, 40, 64, 127):
        assert col[50, k] == math.floor(64 - _pixel_slope(k) * d / LOCAL_MAP_RESOLUTION)
        assert height[k, 50] == pytest.approx(CAMERA_HEIGHT + _pixel_slope(k) * d, abs=1e-5)


def _wall_and_floor(wall: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """Depth of a wall ``wall`` m ahead over a floor, and its label: free floor up to the
    wall, the wall's two rows of cells occupied, unknown beyond."""
    down = -np.array([_pixel_slope(k) for k in range(128)])
    floor = np.where(down > 0, CAMERA_HEIGHT / np.maximum(down, 1e-9), np.inf)
    depth = np.minimum(wall, floor)[:, None].repeat(128, 1).astype(np.float32)
    layout = np.zeros((128, 128), np.int64)
    wall_row = math.floor(128 - wall / LOCAL_MAP_RESOLUTION)
    layout[wall_row + 1:] = FREE
    layout[wall_row - 1:wall_row + 1] = OCCUPIED
    return depth, layout


def test_surfaces_split_a_wall_and_the_floor_by_label():
    from indolayout.saliency import surfaces

    depth, layout = _wall_and_floor()
    s = surfaces(depth[None], layout[None])
    up = np.array([_pixel_slope(k) for k in range(128)])[:, None].repeat(128, 1)
    wall_height = CAMERA_HEIGHT + up * 1.5
    on_wall = depth == np.float32(1.5)
    in_band = on_wall & (wall_height <= 1.5)
    assert in_band.any() and not in_band.all()
    # floor pixels: the row of the cell each lands on, within one cell of the wall's two rows
    # (its foot: occupied surface), or on the free cells before it (floor)
    wall_row = math.floor(128 - 1.5 / LOCAL_MAP_RESOLUTION)
    pix_row = np.floor(128 - depth / np.float32(LOCAL_MAP_RESOLUTION))
    foot = ~on_wall & (pix_row >= wall_row - 2) & (pix_row <= wall_row + 1)
    floor = ~on_wall & (pix_row >= wall_row + 2) & (pix_row < 128)
    assert foot.any() and floor.any()
    np.testing.assert_array_equal(s.occupied[0], in_band | foot)
    np.testing.assert_array_equal(s.floor[0], floor)


def test_focus_ratio_and_attention_focus_by_hand():
    from indolayout.saliency import attention_focus, focus_ratio, token_shares

    surface = np.zeros((2, 4, 4), bool)
    surface[:, :, :1] = True                                 # a quarter of the pixels
    cam = np.stack([np.ones((4, 4)), surface[0] * 3.0])      # uniform; all on the surface
    np.testing.assert_allclose(focus_ratio(cam, surface), [1.0, 4.0])
    assert np.isnan(focus_ratio(np.zeros((1, 4, 4)), surface[:1]))[0]
    np.testing.assert_allclose(token_shares(surface, 2)[0], [0.5, 0.0, 0.5, 0.0])
    attn = np.full((1, 4, 4), 0.25)
    attn[0, 0] = [0.7, 0.1, 0.1, 0.1]
    on = np.array([[True, False, False, False]])
    # token 0 gives 0.7 of its attention to the surface's tokens, which are 1/4 of them
    np.testing.assert_allclose(attention_focus(attn, on), [0.7 / 0.25])
    assert np.isnan(attention_focus(attn, np.zeros((1, 4), bool)))[0]


@pytest.fixture(scope="module")
def tiny_indolayout():
    from indolayout.models import IndoLayout, IndoLayoutConfig

    torch.manual_seed(0)
    cfg = IndoLayoutConfig(encoder="efficientnet_lite0", encoder_pretrained=False)
    return IndoLayout(cfg, load_pretrained=False).eval()


def test_gradcam_matches_a_hook_computation(tiny_indolayout):
    from indolayout.saliency import captured_level, class_score, gradcam

    model = tiny_indolayout
    rgb = torch.rand(2, 3, 128, 128)
    cams = gradcam("indolayout", model, rgb, (OCCUPIED, FREE), level=1)
    # independently: a forward hook on the block that ends level 1 keeps its output
    enc = model.encoder
    tap = [i for i, lvl in enc._taps.items() if lvl == 1][0]
    kept = {}
    hook = enc._blocks[tap].register_forward_hook(lambda m, i, o: kept.update(a=o))
    with torch.enable_grad():
        logits = model(rgb)
        a = kept["a"]
        score = class_score("indolayout", logits, FREE).sum()
        (g,) = torch.autograd.grad(score, a)
    hook.remove()
    cam = torch.relu((g.mean((2, 3), keepdim=True) * a).sum(1, keepdim=True))
    cam = torch.nn.functional.interpolate(cam, size=(128, 128), mode="bilinear")[:, 0]
    np.testing.assert_allclose(cams[FREE], cam.detach().numpy(), rtol=1e-4, atol=1e-7)
    assert cams[OCCUPIED].shape == (2, 128, 128) and (cams[OCCUPIED] >= 0).all()
    # the capture leaves the model as it was
    assert "encode" not in vars(enc)
    with captured_level(enc, 1) as store, torch.no_grad():
        out = model(rgb)
    assert store[0].shape[:2] == (2, enc.channels[1])
    with torch.no_grad():
        torch.testing.assert_close(out, model(rgb))


def test_attention_weights_are_rows_of_a_softmax_over_the_tokens(tiny_indolayout):
    from indolayout.saliency import attention_maps

    model = tiny_indolayout
    rgb = torch.rand(2, 3, 128, 128)
    attn = attention_maps(model, rgb)
    n = model.config.grid ** 2
    assert attn.shape == (2, n, n) and (attn >= 0).all()
    torch.testing.assert_close(attn.sum(-1), torch.ones(2, n))
    # the tokens refactor keeps forward: the transformer over tokens() gives forward's map
    with torch.no_grad():
        t = model.transformer(model.tokens(rgb))
        x = t.transpose(1, 2).reshape(2, -1, model.config.grid, model.config.grid)
        torch.testing.assert_close(model.head(model.decoder(x)), model(rgb))


def test_saliency_of_a_model_without_rgb_encoder_is_refused():
    from indolayout.saliency import rgb_encoder

    with pytest.raises(ValueError, match="RGB-only"):
        rgb_encoder("occant_rgbd", torch.nn.Identity())


def test_saliency_command_writes_table_figure_and_json(toy_layout_root, tmp_path):
    from experiments.saliency import main

    out = tmp_path / "sal"
    assert main(["--data", str(toy_layout_root), "--split", "main/val", "--max-samples", "6",
                 "--batch-size", "4", "--figure-frames", "2", "--out", str(out)]) == 0
    res = json.loads((out / "saliency.json").read_text())
    assert set(res["rows"]) == {"indolayout", "ans", "occant"}
    assert set(res["rows"]["indolayout"]) == {"occupied", "free", "attention"}
    assert len(res["frames"]) == 6
    assert all(len(v) == 6 for v in res["per_frame"]["ans"].values())
    assert (out / "saliency.png").stat().st_size > 1000
    assert "| indolayout | self-attention |" in (out / "saliency.md").read_text()
