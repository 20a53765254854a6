#!/usr/bin/env bash
# How IndoLayout's attention block starts on the pretrained encoder (issue 30), chosen on train
# houses only, before Table 6.2's long runs: the "+ self-attention" variant (no discriminator,
# no boundary loss) trained for STEPS with each --attention-init, best.pt picked on
# main/select, both runs side by side with one thread each. The rule (docs/decisions.md): the
# higher main/select mIoU wins.
#   bash scripts/choose_attention_init.sh [STEPS] [RUNS_DIR]
set -euo pipefail
steps=${1:-400}
runs=${2:-runs/attention_init}
py=${PYTHON:-python}
mkdir -p "$runs"
for init in standard zero; do
  OMP_NUM_THREADS=1 "$py" -m experiments.train_mapper --model indolayout \
    --encoder efficientnet_lite0 --token-grid 8 --precision fp32 --preset cpu \
    --data data/indoscene --val-split main/select --no-discriminator --no-boundary \
    --max-steps "$steps" --workers 0 --attention-init "$init" --no-progress \
    --out "$runs/$init" > "$runs/$init.log" 2>&1 &
done
wait
for init in standard zero; do
  printf '%s: ' "$init"
  "$py" -c "import json,sys; s=json.load(open(sys.argv[1])); print(round(100*s['best_val_iou_mean'],2), 'mIoU on main/select at step', s['best_step'])" "$runs/$init/summary.json"
done
