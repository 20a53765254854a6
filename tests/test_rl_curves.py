"""experiments.rl_curves reads SB3's TensorBoard scalars back and plots them."""

from __future__ import annotations

import json

from experiments import rl_curves


def test_curves_round_trip_through_tensorboard(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    run = tmp_path / "lp"
    for part, steps in (("ppo_1", (100, 200)), ("ppo_2", (300,))):  # a resumed run: two files
        w = SummaryWriter(str(run / "tb" / part))
        for s in steps:
            w.add_scalar("rollout/ep_rew_mean", s / 100.0, s)
            w.add_scalar("rollout/ep_len_mean", 40.0 - s / 100.0, s)
        w.close()
    out = tmp_path / "res" / "curves"
    assert rl_curves.main(["--run", str(run), "--out", str(out)]) == 0
    data = json.loads(out.with_suffix(".json").read_text())["curves"]["lp"]
    assert data["rollout/ep_rew_mean"] == [[100, 1.0], [200, 2.0], [300, 3.0]]
    assert [v for _, v in data["rollout/ep_len_mean"]] == [39.0, 38.0, 37.0]
    assert data["time/fps"] == []
    assert out.with_suffix(".png").stat().st_size > 1000


def test_a_folder_without_logs_is_a_clear_error(tmp_path, capsys):
    assert rl_curves.main(["--run", str(tmp_path / "nothing")]) == 2
    assert "no TensorBoard logs" in capsys.readouterr().err
