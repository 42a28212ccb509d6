#!/usr/bin/env bash
# The committed multi-seed runs (docs/sweeps.md, "Training seeds"; docs/reproduction/authors_code.md),
# one stage after another, each resumable: rerun the same command and `reqiba sweep` reuses every
# finished point (each is saved as soon as it finishes; a killed run loses only the points running).
# The script commits nothing: copy each finished stage's outputs into docs/results/ and commit them.
#
# Usage:  scripts/seed_sweeps.sh [OUT_DIR]        (default seed_runs: the committed point store)
#         scripts/seed_sweeps.sh --status [OUT_DIR]   what is finished and what remains, with its CPU
#                                                     estimate (plans every stage, runs nothing)
#   WORKERS=2        worker processes (default 2: the project's 2-core machine)
#   ONLY="height"    the stages to run, of: height others presets (default: all three, in this order)
#   SMOKE=1          a tiny run at a small size (a few minutes) into OUT_DIR/smoke, to check the script
#   REQIBA=reqiba    the command (default: reqiba on the PATH)
#   AUTHORS_EPISODES=1000   training episodes of the authors preset (its own 1000 by default; each
#                    seed then costs ~3.3 h of CPU: give fewer to shorten the presets stage, and say so)
#
# Stages (fast preset, ours: 500 training episodes, online = the last 375, 100 held-out episodes):
#   height   REQIBA and REQIBA over predicted-SINR candidates with 5 training seeds, the two ablations
#            (DDQN No Int. / With Int.) with 3; every baseline and both optima on the same episodes.
#   others   bs_density, building_density, beamwidth, handover_penalty, turn_probability: REQIBA and
#            the recommended agent (predicted-SINR REQIBA until the look-ahead agent lands) with 3 seeds,
#            the ablations with 1 (their rows say training_seeds=1). The Table I points are the height
#            stage's (same out-dir, same budget), so they are reused.
#   presets  REQIBA at 100 m, 3 seeds, presets authors, paper (2000 episodes) and fast, each into
#            OUT_DIR/presets/<preset> ("paper" beside "fast" on the same seeds).
#
# CPU time (measured on the 2-core machine: bench/train_speed.py gives 2.2 / 14 / 129 ms of CPU per
# env step for fast / paper / authors; the point times of the committed one-seed sweeps): per training
# seed and value, fast preset, REQIBA ~2-2.5 min, REQIBA over predicted-SINR candidates ~2.5-5 min,
# DDQN (No Int.) ~1.5-4.5 min, DDQN (With Int.) ~3.5-8 min, a baselines point ~0.5-1 min; paper preset
# REQIBA ~47 min; authors preset ~3.3 h. Stages: height ~5 h, others ~10 h, presets ~12.5 h of CPU,
# about half that in wall time on 2 workers (~14 h in all).
set -euo pipefail
STATUS=0
if [[ "${1:-}" == --status ]]; then STATUS=1; shift; fi
OUT=${1:-seed_runs}
WORKERS=${WORKERS:-2}
ONLY=${ONLY:-"height others presets"}
REQIBA=${REQIBA:-reqiba}
SEEDS5="0 1 2 3 4"
SEEDS3="0 1 2"
LEARNED="ipnn ipnn:predicted_sinr none raw"
# The look-ahead agent (preset `lookahead`, candidate rule `lookahead` with `lookahead_steps=8`: its
# preset's scenario, which `reqiba sweep` does not apply by itself) has its own out-dir: a sweep's CSV
# holds one preset's runs.
SMOKE=${SMOKE:-0}
SMALL=()
# the smoke run: one or two values per sweep, 3 episodes of 10 steps, 2 held-out episodes, 3 baselines
declare -A SMOKE_VALUES=([height]="20 100" [bs_density]=1 [building_density]=100 [beamwidth]=30
                         [handover_penalty]=0 [turn_probability]=0.5)
if [[ "$SMOKE" == 1 ]]; then
  OUT="$OUT/smoke"
  SMALL=(--episodes 3 --last-k 2 --eval-episodes 2 --schemes closest ipnn_sinr optimum
         --env episode_steps=10 n_interferers=10 --no-tensorboard --no-models --no-plots
         --hyperparams learning_starts=10 batch_size=8 gradient_steps=1)
fi

# CPU minutes per point (estimates above, fast preset unless named): by preset and point kind
cpu_minutes() {  # cpu_minutes PRESET POINT_NAME
  local preset=$1 point=$2
  case "$preset:$point" in
    paper:*train_*) echo 47 ;;
    authors:*train_*) echo 200 ;;
    *candidate_rule=lookahead*train_*) echo 3.3 ;;
    *candidate_rule=predicted_sinr*train_*) echo 3.8 ;;
    *train_none_*) echo 3 ;;
    *train_raw_*) echo 5.8 ;;
    *train_*) echo 2.3 ;;
    *) echo 0.8 ;;
  esac
}

status() {  # status OUT_DIR PRESET SWEEP_ARGS...: finished / remaining points of one sweep and the CPU left
  local out=$1 preset=$2; shift 2
  local plan done=0 left=0 minutes=0 line point
  plan=$("$REQIBA" sweep "$@" --workers 1 --out-dir "$out" --plan 2>&1) || { echo "$plan" >&2; exit 1; }
  while IFS= read -r line; do
    case $line in
      finished*) done=$((done + 1)) ;;
      "to run"*)
        left=$((left + 1)); point=${line#to run }
        minutes=$(awk -v a="$minutes" -v b="$(cpu_minutes "$preset" "$point")" 'BEGIN { print a + b }') ;;
    esac
  done <<< "$plan"
  printf '%-60s %4d finished %4d to run  ~%6.1f h CPU\n' "$out ($preset $1)" "$done" "$left" \
    "$(awk -v m="$minutes" 'BEGIN { print m / 60 }')"
}

sweep() {  # sweep OUT_DIR PRESET SWEEP ARGS...: one resumable `reqiba sweep`, niced, logged beside its outputs
  local out=$1 preset=$2 name=$3; shift 3
  local args=("$name" "$@" --preset "$preset" --eval-episodes 100 --no-models --no-tensorboard)
  # shellcheck disable=SC2206  # SMOKE_VALUES holds word lists
  [[ "$SMOKE" == 1 ]] && args+=(--values ${SMOKE_VALUES[$name]} "${SMALL[@]}")
  if [[ "$STATUS" == 1 ]]; then status "$out" "$preset" "${args[@]}"; return; fi
  mkdir -p "$out"
  echo "== $(date -u +%FT%TZ) reqiba sweep ${args[*]} --workers $WORKERS --out-dir $out" | tee -a "$out/seed_sweeps.log"
  nice -n 5 "$REQIBA" sweep "${args[@]}" --workers "$WORKERS" --out-dir "$out" 2>&1 | tee -a "$out/seed_sweeps.log"
}

for stage in $ONLY; do
  case $stage in
    height)
      # shellcheck disable=SC2086  # the seed and variant lists are word lists
      sweep "$OUT" fast height --seeds $SEEDS5 --interference $LEARNED --variant-seeds none=0,1,2 raw=0,1,2
      sweep "$OUT/lookahead" lookahead height --seeds $SEEDS5 --interference ipnn:lookahead --env lookahead_steps=8
      ;;
    others)
      for s in bs_density building_density beamwidth handover_penalty turn_probability; do
        # shellcheck disable=SC2086
        sweep "$OUT" fast "$s" --seeds $SEEDS3 --interference $LEARNED --variant-seeds none=0 raw=0
        sweep "$OUT/lookahead" lookahead "$s" --seeds $SEEDS3 --interference ipnn:lookahead --env lookahead_steps=8
      done
      ;;
    presets)
      for p in authors paper fast; do
        extra=(--values 100)
        [[ "$SMOKE" == 1 ]] && extra=()  # the smoke run's values and episodes
        [[ "$SMOKE" != 1 && "$p" == authors ]] && extra+=(--episodes "${AUTHORS_EPISODES:-1000}")
        # shellcheck disable=SC2086
        sweep "$OUT/presets/$p" "$p" height "${extra[@]}" --seeds $SEEDS3 --interference ipnn
      done
      ;;
    *) echo "unknown stage $stage: allowed height others presets" >&2; exit 2 ;;
  esac
done
[[ "$STATUS" == 1 ]] || echo "done: outputs under $OUT (copy <sweep>.csv, <sweep>_per_seed.csv, <sweep>.md and the PNGs into docs/results/)"
