#!/usr/bin/env bash
# Table 6.2 at the shipped budget (issue 30): the 7 runs of the ablation_seeds suite, one after
# another (each 3 epochs of main/train, best.pt picked on main/select, the "standard" attention
# start chosen by scripts/choose_attention_init.sh), and after each finished run the table is
# rebuilt, which evaluates that run on main/val and writes its record
# (<out>/runs/<run>.json). Commit the records: a machine's checkpoints do not outlive it, the
# records do, and the table rebuilds from them. Finished runs are skipped, an interrupted one
# resumes from its last checkpoint (on the same machine).
#   bash scripts/ablation_full.sh [RUNS_DIR] [OUT_DIR] [RUN ...]
set -euo pipefail
runs=${1:-runs/ablation_full}
out=${2:-results/layout/ablation_full}
shift 2 || true
py=${PYTHON:-python}
order=(ablation_base ablation_boundary ablation_discriminator ablation_attention indolayout
       ablation_base_seed1 indolayout_seed1)
[ $# -gt 0 ] && order=("$@")
for run in "${order[@]}"; do
  if [ -f "$out/runs/$run.json" ] && [ ! -f "$runs/$run/best.pt" ]; then
    echo "$run: recorded already ($out/runs/$run.json)"; continue
  fi
  "$py" -m experiments.train_suite --suite ablation_seeds --only "$run" \
    --encoder efficientnet_lite0 --token-grid 8 --precision fp32 --epochs 3 \
    --val-split main/select --runs "$runs"
  "$py" -m experiments.layout_tables --table ablation --runs "$runs" --out "$out" \
    --precision fp32 --models indolayout
done
