from __future__ import annotations

import pytest
import torch

from indolayout.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from indolayout.losses import (
    boundary_loss,
    boundary_map,
    indolayout_loss,
    two_channel_bce,
    two_channel_targets,
    weighted_ce,
)
from indolayout.models import build_model


def test_boundary_map_marks_class_changes_only():
    t = torch.zeros(1, 8, 8, dtype=torch.long)
    t[0, :, 4:] = 2
    b = boundary_map(t)[0, 0]
    assert (b[:, 3] > 0.5).all() and (b[:, :3] < 1e-5).all() and (b[:, 4:] < 1e-5).all()


def test_perfect_prediction_has_lower_losses():
    t = torch.randint(0, 3, (2, 32, 32))
    perfect = torch.nn.functional.one_hot(t, 3).permute(0, 3, 1, 2).float() * 20
    noisy = torch.randn(2, 3, 32, 32)
    assert weighted_ce(perfect, t) < weighted_ce(noisy, t)
    assert boundary_loss(perfect, t) < boundary_loss(noisy, t)
    assert boundary_loss(perfect, t) < 1e-3


def test_weighted_ce_uses_the_class_weights():
    t = torch.tensor([[[1]]])
    logits = torch.zeros(1, 3, 1, 1)
    assert weighted_ce(logits, t).item() == pytest.approx(torch.log(torch.tensor(3.0)).item())
    terms = indolayout_loss(logits, t, disc_fake_logits=torch.zeros(1, 1, 1, 1))
    assert terms["total"] == pytest.approx(
        (terms["ce"] + 0.001 * terms["boundary"] + 0.01 * terms["gen"]).item())


def test_two_channel_targets_and_bce():
    t = torch.tensor([[[0, 1, 2]]])
    assert two_channel_targets(t)[0, :, 0].tolist() == [[0.0, 1.0, 0.0], [0.0, 1.0, 1.0]]
    good = torch.tensor([[[[-9.0, 9.0, -9.0]], [[-9.0, 9.0, 9.0]]]])
    assert two_channel_bce(good, t) < 1e-3 < two_channel_bce(-good, t)


def test_checkpoint_round_trip_and_errors(tmp_path):
    torch.manual_seed(0)
    m = build_model("indolayout").eval()
    x = torch.rand(1, 3, 128, 128)
    path = save_checkpoint(tmp_path / "m.pt", "indolayout", m, meta={"val_miou": 0.5})
    m2, blob = load_checkpoint(path, expect="indolayout")
    with torch.no_grad():
        assert torch.equal(m(x), m2(x))
    assert blob["meta"]["val_miou"] == 0.5
    half, _ = load_checkpoint(save_checkpoint(tmp_path / "h.pt", "indolayout", m, half=True))
    with torch.no_grad():
        assert (m(x) - half(x)).abs().max() < 0.1
    with pytest.raises(CheckpointError, match="not 'ans'"):
        load_checkpoint(path, expect="ans")
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(tmp_path / "bad.pt")
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "none.pt")
    blob["config"]["token_channels"] = 64
    torch.save(blob, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="do not match"):
        load_checkpoint(tmp_path / "mismatch.pt")


def test_int8_checkpoint_is_a_quarter_of_float32_and_close(tmp_path):
    import torch

    from indolayout.checkpoints import load_checkpoint, quantize_int8, save_checkpoint
    from indolayout.models import build_model

    torch.manual_seed(0)
    model = build_model("indolayout").eval()
    f32 = save_checkpoint(tmp_path / "f32.pt", "indolayout", model)
    q8 = save_checkpoint(tmp_path / "q8.pt", "indolayout", model, precision="int8")
    assert q8.stat().st_size < 0.3 * f32.stat().st_size
    back, blob = load_checkpoint(q8)
    assert blob["precision"] == "int8"
    x = torch.rand(2, 3, 128, 128)
    with torch.no_grad():
        a, b = model(x), back(x)
    assert (a.argmax(1) == b.argmax(1)).float().mean() > 0.97
    w = torch.randn(8, 3, 3, 3)
    q, s = quantize_int8(w)
    assert q.dtype == torch.int8 and torch.allclose(q.float() * s[:, None, None, None], w,
                                                    atol=float(s.max()) / 2 + 1e-7)
