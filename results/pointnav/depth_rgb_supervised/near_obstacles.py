import numpy as np, sys
from agents.mappers import make_mapper
from indolayout.data.dataset import IndoSceneDataset
from pointnav_env.local_maps import visible_local_map
ds = IndoSceneDataset("data/indoscene", "main/val", with_depth=True)
m = make_mapper("depth_rgb", checkpoint="indolayout/weights/depth_rgb_supervised.pt", precision="fp32")
idx = np.linspace(0, len(ds) - 1, 120).astype(int)
near = slice(128 - 20, 128)  # rows within 0.5 m ahead of the camera (0.025 m cells)
cols = slice(64 - 10, 64 + 10)  # the 0.5 m wide corridor in front of the body
pred_occ, true_occ, pred_free_true_occ, rel_err_bottom = [], [], [], []
for i in idx:
    item = ds[int(i)]
    rgb = (item["rgb"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    depth = item["depth"][0].numpy()
    probs = m.predict({"rgb": rgb})
    pred = probs.argmax(0)
    true = visible_local_map(depth)
    pred_occ.append((pred[near, cols] == 1).mean()); true_occ.append((true[near, cols] == 1).mean())
print(f"frames {len(idx)}: occupied share of the 0.5 x 0.5 m in front of the body: predicted {np.mean(pred_occ):.3f}, from true depth {np.mean(true_occ):.3f}; frames with any predicted occupied cell there {np.mean(np.array(pred_occ) > 0):.2f} vs true {np.mean(np.array(true_occ) > 0):.2f}")
