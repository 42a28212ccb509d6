#!/usr/bin/env bash
# Diagnostic (ours): REQIBA over predicted-SINR candidates with gamma 0.5 (the paper: 0.1) at the five
# heights, fast preset, seed 0. Both gammas are then evaluated on FRESH held-out seeds 3000000..3000099
# (not the sweep's 2000000.., which were used to pick gamma 0.5 at 150 m), with ipnn_sinr and the optima.
# Usage: run.sh SWEEP_OUT_DIR WORK_DIR   (SWEEP_OUT_DIR: the --out-dir of
#   `reqiba sweep height --preset fast --eval-episodes 100`, whose gamma-0.1 models are evaluated again)
set -u
M=$(realpath "${1:?SWEEP_OUT_DIR}")/models
mkdir -p "${2:?WORK_DIR}" && cd "$2"
export OMP_NUM_THREADS=1
R=reqiba
declare -A G01=([20]="$M/candidate_rule=predicted_sinr,uav_height_m=20/train_ipnn_seed0_57def66182.zip"
                [50]="$M/candidate_rule=predicted_sinr,uav_height_m=50/train_ipnn_seed0_77457b6dc3.zip"
                [100]="$M/candidate_rule=predicted_sinr/train_ipnn_seed0_e5b6379cb9.zip"
                [150]="$M/candidate_rule=predicted_sinr,uav_height_m=150/train_ipnn_seed0_5446bc7da7.zip"
                [200]="$M/candidate_rule=predicted_sinr,uav_height_m=200/train_ipnn_seed0_f5896cf7da.zip")
for h in 150 20 50 100 200; do
  [ -f g05_$h.zip ] || $R train --preset fast --env uav_height_m=$h candidate_rule=predicted_sinr \
      --hyperparams gamma=0.5 --seed 0 --output g05_$h.zip --no-progress > train_$h.log 2>&1
  [ -f fresh_$h/summary.csv ] || $R evaluate --model gamma01=${G01[$h]} --model gamma05=g05_$h.zip \
      --schemes ipnn_sinr optimum_candidates --episodes 100 --seed 3000000 --out-dir fresh_$h --no-progress \
      > eval_$h.log 2>&1
done
# the paper's REQIBA (paper candidates, gamma 0.1) on the same fresh seeds at 100 m
[ -f fresh_paper_100/summary.csv ] || $R evaluate --model reqiba_paper="$(ls "$M"/table1/train_ipnn_seed0_*.zip)" \
    --schemes closest --episodes 100 --seed 3000000 --out-dir fresh_paper_100 --no-progress > eval_paper_100.log 2>&1
python -m reqiba_sb3.cli.paired_table fresh_20 fresh_50 fresh_100 fresh_150 fresh_200 \
    --reference ipnn_sinr --labels "20 m" "50 m" "100 m" "150 m" "200 m"
