"""Layout models: shapes, parameter budgets, torchvision-compatible encoder, learning."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from indolayout.models import (
    MODELS,
    PatchDiscriminator,
    ResNet18,
    build_model,
    load_torchvision_weights,
    two_channel_to_classes,
)

TORCHVISION_RESNET18_PARAMS = 11_689_512  # torchvision's resnet18(), classifier included
FC_PARAMS = 512 * 1000 + 1000


def _params(m) -> int:
    return sum(p.numel() for p in m.parameters())


def _forward(name, m, x):
    if name == "occant_rgbd":
        return m(x, torch.rand(x.shape[0], 2, 128, 128))
    return m(x)


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("size", [128, 256])
def test_shapes_and_ranges(name, size):
    torch.manual_seed(0)
    m = build_model(name, input_size=size).eval()
    with torch.no_grad():
        y = _forward(name, m, torch.rand(2, 3, size, size))
    channels = 3 if MODELS[name].three_class else 2
    assert y.shape == (2, channels, 128, 128) and torch.isfinite(y).all()
    if channels == 2:
        classes = two_channel_to_classes(y)
        assert classes.shape == (2, 128, 128) and set(classes.unique().tolist()) <= {0, 1, 2}


def test_wrong_input_shape_is_named():
    with pytest.raises(ValueError, match=r"\(B, 3, 128, 128\)"):
        build_model("indolayout")(torch.rand(1, 3, 100, 100))
    with pytest.raises(ValueError, match="projection"):
        build_model("occant_rgbd")(torch.rand(1, 3, 128, 128))
    with pytest.raises(ValueError, match="valid models"):
        build_model("unet")


def test_parameter_budgets_follow_the_thesis_ordering():
    assert _params(ResNet18()) == TORCHVISION_RESNET18_PARAMS - FC_PARAMS
    indo, occant = _params(build_model("indolayout")), _params(build_model("occant"))
    assert indo < occant  # thesis: 14.35 M vs 19.86 M
    assert 10e6 < indo < 16e6 and 16e6 < occant < 23e6


def test_torchvision_named_weights_load(tmp_path):
    src = ResNet18()
    for p in src.parameters():
        torch.nn.init.normal_(p)
    state = dict(src.state_dict())
    state["fc.weight"], state["fc.bias"] = torch.zeros(1000, 512), torch.zeros(1000)
    path = tmp_path / "resnet18-tv.pth"
    torch.save(state, path)
    dst = ResNet18()
    assert sorted(load_torchvision_weights(dst, path)) == ["fc.bias", "fc.weight"]
    for (k, a), b in zip(src.state_dict().items(), dst.state_dict().values(), strict=False):
        assert torch.equal(a, b), k
    bad = tmp_path / "bad.pth"
    torch.save({"conv1.weight": torch.zeros(1)}, bad)
    with pytest.raises((ValueError, RuntimeError)):
        load_torchvision_weights(ResNet18(), bad)
    with pytest.raises(FileNotFoundError, match="nothing is downloaded"):
        load_torchvision_weights(ResNet18(), tmp_path / "none.pth")


def test_one_step_lowers_the_loss_on_a_fixed_batch():
    torch.manual_seed(0)
    x = torch.rand(4, 3, 128, 128)
    target = torch.randint(0, 3, (4, 128, 128))
    for name in ("indolayout", "ans"):
        m = build_model(name)
        opt = torch.optim.Adam(m.parameters(), lr=1e-3)
        losses = []
        for _ in range(3):
            y = m(x)
            if name == "indolayout":
                loss = F.cross_entropy(y, target)
            else:
                loss = F.binary_cross_entropy_with_logits(
                    y, torch.stack([target == 1, target > 0], 1).float())
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
        assert losses[-1] < losses[0], (name, losses)


def test_two_channel_conversion_rule():
    logit = lambda p: torch.logit(torch.tensor(p))
    cells = torch.stack([torch.stack([logit(0.9), logit(0.9)]),   # occupied
                         torch.stack([logit(0.2), logit(0.9)]),   # free
                         torch.stack([logit(0.9), logit(0.3)])])  # unexplored -> unknown
    out = two_channel_to_classes(cells.T.reshape(1, 2, 1, 3))
    assert out.flatten().tolist() == [1, 2, 0]


def test_patch_discriminator_shape():
    assert PatchDiscriminator()(torch.rand(2, 3, 128, 128)).shape == (2, 1, 8, 8)


def test_new_indolayout_sees_an_8x8_token_grid_at_128px():
    m = build_model("indolayout").eval()
    assert m.config.token_grid == 8 and m.config.feature_stride == 16
    assert m.transformer.pos.shape == (1, 64, 128)
    seen = {}
    m.reduce.register_forward_hook(lambda mod, inp, out: seen.update(tokens=out.shape))
    with torch.no_grad():
        m(torch.rand(1, 3, 128, 128))
    assert seen["tokens"] == (1, 128, 8, 8)
    old = build_model("indolayout", token_grid=2, decoder_channels=(128, 128, 64, 64, 32, 32, 16))
    assert old.transformer.pos.shape == (1, 4, 128)
    with pytest.raises(ValueError, match="token grids 8 \\(stride 16\\), 4 \\(stride 32\\), 2"):
        build_model("indolayout", token_grid=16)


def test_dilated_resnet_keeps_the_parameters():
    plain, dilated = ResNet18(), ResNet18(output_stride=16)
    assert {k: v.shape for k, v in plain.state_dict().items()} == \
        {k: v.shape for k, v in dilated.state_dict().items()}
    feats = dilated.encode(torch.rand(1, 3, 128, 128))
    assert [f.shape[-1] for f in feats] == [32, 16, 8, 8] and dilated.strides == (4, 8, 16, 16)


@pytest.mark.slow
def test_checkpoints_without_the_new_fields_build_their_old_architecture(tmp_path):
    from indolayout.checkpoints import load_checkpoint, read_checkpoint, save_checkpoint

    torch.manual_seed(0)
    legacy = {"indolayout": {"token_grid": 2, "decoder_channels": (128, 128, 64, 64, 32, 32, 16)},
              "ans": {}, "occant": {}, "occant_rgbd": {}}
    x = torch.rand(1, 3, 128, 128)
    for name, over in legacy.items():
        model = build_model(name, **over).eval()
        path = save_checkpoint(tmp_path / f"{name}.pt", name, model)
        blob = read_checkpoint(path)
        for field in ("token_grid", "encoder", "encoder_pretrained"):  # as written before them
            blob["config"].pop(field, None)
        torch.save(blob, path)
        loaded, _ = load_checkpoint(path, expect=name)
        assert loaded.config.encoder == "resnet18" and not loaded.config.encoder_pretrained
        args = (x, torch.ones(1, 2, 128, 128)) if name == "occant_rgbd" else (x,)
        with torch.no_grad():
            assert torch.equal(loaded(*args), model(*args)), name
    assert load_checkpoint(tmp_path / "indolayout.pt")[0].config.token_grid == 2


def test_shipped_weights_still_load_with_their_architecture():
    from indolayout.weights import load_mapper, read_manifest

    for name, entry in read_manifest().items():
        model = load_mapper(name)
        trained = entry["train_config"] or {}
        assert model.config.encoder == (trained.get("encoder") or "resnet18")
        if name == "indolayout":  # the grid it was trained with (2 x 2 before token_grid existed)
            grid = trained.get("token_grid") or 2
            assert model.config.token_grid == grid
            assert model.transformer.pos.shape[1] == grid * grid


@pytest.mark.parametrize("name", list(MODELS))
def test_efficientnet_encoder_shapes(name):
    m = build_model(name, encoder="efficientnet_lite0").eval()  # from scratch: no file needed
    with torch.no_grad():
        y = _forward(name, m, torch.rand(1, 3, 128, 128))
    assert y.shape[-2:] == (128, 128) and torch.isfinite(y).all()
    with pytest.raises(ValueError, match="valid encoders"):
        build_model(name, encoder="vgg16")
    with pytest.raises(ValueError, match="no pretrained ResNet-18"):
        build_model(name, encoder_pretrained=True)


def test_registry_entries_describe_their_models():
    """Each registry field matches what the built model does: output channels, depth input,
    and the mapper table follows the model table."""
    from agents.mappers import LEARNED, MAPPER_REGISTRY
    from indolayout.models import MODELS, build_model, get_spec

    for name, spec in MODELS.items():
        model = build_model(name, encoder_pretrained=False).eval()
        rgb = torch.rand(1, 3, 128, 128)
        with torch.no_grad():
            out = model(rgb, torch.zeros(1, 2, 128, 128)) if spec.needs_depth else model(rgb)
        assert out.shape[1] == (3 if spec.three_class else 2), name
        assert MAPPER_REGISTRY[name].learned and MAPPER_REGISTRY[name].label == spec.label
        assert ("depth" in MAPPER_REGISTRY[name].needs) == spec.needs_depth
    assert set(LEARNED) == set(MODELS)
    with pytest.raises(ValueError, match="valid models"):
        get_spec("unet")


def test_zero_init_attention_starts_as_the_identity_and_then_learns():
    from indolayout.models.indolayout_net import TransformerBlock

    torch.manual_seed(0)
    x = torch.randn(2, 64, 128)
    zero = TransformerBlock(128, 4, 64, init="zero")
    assert torch.equal(zero(x), x)  # both branch scales 0, positions only in the query/key
    assert not torch.equal(TransformerBlock(128, 4, 64)(x), x)
    loss = (zero(x) - x.roll(1, dims=1)).pow(2).mean()
    loss.backward()  # the scales get a gradient at once, so the branches can open
    assert zero.scale_attn.grad.abs().sum() > 0 and zero.scale_mlp.grad.abs().sum() > 0
    m = build_model("indolayout", attention_init="zero")
    assert m.transformer.zero_init and not build_model("indolayout").transformer.zero_init
    with pytest.raises(ValueError, match="unknown attention_init 'half'"):
        build_model("indolayout", attention_init="half")
