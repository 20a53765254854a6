"""Why depth_rgb (supervised) boxes the agent in: predicted obstacles just ahead of the body.

    python results/pointnav/depth_rgb_supervised/near_obstacles.py

On 120 frames spread over main/val: the share of the 0.5 x 0.5 m in front of the body that the
projection of (a) the true depth, (b) the network's depth, (c) the network's depth with its
outer 8-pixel border replaced by the true depth marks occupied, and the share of frames with
any such cell. (c) tells whether the border is where the near obstacles come from.
"""

import numpy as np
import torch

from indolayout.checkpoints import load_checkpoint
from indolayout.data.dataset import IndoSceneDataset
from pointnav_env.local_maps import visible_local_map

ds = IndoSceneDataset("data/indoscene", "main/val", with_depth=True)
model, _ = load_checkpoint("indolayout/weights/depth_rgb_supervised.pt")
model = model.float().eval()
idx = np.linspace(0, len(ds) - 1, 120).astype(int)
near, cols = slice(128 - 20, 128), slice(64 - 10, 64 + 10)  # 0.025 m cells
shares = {"true depth": [], "predicted": [], "predicted, true border": []}
# where the too-near pixels are: median predicted / true depth by image band (rows)
ratios = {"top third": [], "middle third": [], "bottom third": []}
for i in idx:
    item = ds[int(i)]
    true = item["depth"][0].numpy()
    with torch.no_grad():
        pred = model.predict_depth(item["rgb"][None])[0, 0].numpy()
    mixed = true.copy()
    mixed[8:-8, 8:-8] = pred[8:-8, 8:-8]
    for name, d in (("true depth", true), ("predicted", pred), ("predicted, true border", mixed)):
        shares[name].append((visible_local_map(d)[near, cols] == 1).mean())
    ok = true > 0.1
    for name, rows in zip(ratios, (slice(0, 43), slice(43, 86), slice(86, 128)), strict=False):
        m = ok[rows]
        if m.any():
            ratios[name].append(np.median(pred[rows][m] / true[rows][m]))
for name, v in shares.items():
    v = np.array(v)
    print(f"{name}: occupied share {v.mean():.3f}, frames with any {np.mean(v > 0):.2f}")
for name, v in ratios.items():
    print(f"{name}: median predicted / true depth {np.median(v):.3f} "
          f"(10th percentile over frames {np.percentile(v, 10):.3f})")
