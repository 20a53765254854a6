#!/usr/bin/env bash
# The four layout mappers on world v2: each fine-tuned from its shipped v1 weights on the v2
# train splits (checkpoints chosen on main_v2/select, train-side houses), then shipped as
# indolayout/weights/<model>_v2.pt (SHIP=0: not shipped). Resumable: rerun it after an
# interruption.
#   bash scripts/train_world_v2.sh [STEPS=300] [AUGMENT_LOOK=standard] [MODELS...]
# (300 steps and the standard look were chosen on main_v2/select: docs/world_v2.md).
set -euo pipefail
steps=${1:-300}
look=${2:-standard}
shift $(( $# > 2 ? 2 : $# )) || true
models=("$@")
[ ${#models[@]} -eq 0 ] && models=(indolayout ans occant occant_rgbd)
py=${PYTHON:-python}
for m in "${models[@]}"; do
  extra=()
  [ "$m" = indolayout ] && extra+=(--token-grid 8)
  [ "${SHIP:-1}" = 1 ] && extra+=(--ship "${m}_v2")
  out=runs/v2_${m}_${steps}_${look}
  "$py" -m experiments.train_mapper --model "$m" --encoder efficientnet_lite0 "${extra[@]}" \
    --precision fp32 --preset cpu --data data/indoscene --init-from "indolayout/weights/$m.pt" \
    --train-split main_v2/train+nav_v2/train --val-split main_v2/select --max-steps "$steps" \
    --lr 1e-4 --warmup-steps 50 --val-every 200 --augment-look "$look" --workers 1 \
    --no-progress --out "$out"
done
