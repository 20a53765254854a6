#!/usr/bin/env bash
# Which colour augmentation the v2 mappers train with, chosen on train-side houses only:
# IndoLayout fine-tuned for STEPS with each augment_look, then scored on main_v2/select (the
# look it trained on) and main/select (world v1's look, which no v2 training frame has).
#   bash scripts/choose_look_v2.sh [STEPS]
set -euo pipefail
steps=${1:-300}
py=${PYTHON:-python}
for look in standard look; do
  SHIP=0 bash scripts/train_world_v2.sh "$steps" "$look" indolayout
  "$py" -m experiments.layout_tables --table comparison --models indolayout \
    --checkpoint "indolayout=runs/v2_indolayout_${steps}_${look}/best.pt" \
    --splits main_v2/select,main/select --precision fp32 --out "results/layout/look_choice/$look"
done
