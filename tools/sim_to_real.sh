#!/usr/bin/env bash
# The sim-to-real experiment of docs/training.md ("The sim-to-real experiment"), from nothing to the
# table: the 800 expert demos and their 520 goal variations, the two-stage sim actor and its DAgger
# round, 15 real-domain demos per task, the fine-tunes from sim and from scratch, and the closed-loop
# evaluation of sim only / scratch / from sim in the real domain (oracle instructions, 20 per task).
#
#   bash tools/sim_to_real.sh [--colour] [WORK_DIR]  # default: the current folder; writes WORK/data, runs, out
#
# --colour: the DAgger actor trained with colour jitter (training/actor_dagger_colour.yaml and
# actor_approach_yaw_colour.yaml) in runs/dagger_colour*, fine-tuned into runs/ft_colour, evaluated into
# out/sim_to_real_colour; the demos, rollouts, real15 and the scratch run are shared with the plain one.
# Then ft_colour's stage two again on the real crops half and half with the sim ones (runs/ft_s2mix,
# finetune_dagger_mix_two.yaml) and a refiner of the presses beside it (runs/dagger_colour_presses,
# runs/ft_presses: actor_refine_presses_colour.yaml, finetune_dagger_presses.yaml), both evaluated
# into out/sim_to_real_colour_presses (about an hour more); then both refiners, and stage one too,
# fine-tuned with each real crop's repeats in other words (runs/ft_reworded, runs/ft_reworded_all),
# evaluated in two wordings into out/sim_to_real_colour_reworded (about 1.5 hours more); last, the three
# rows again under the oracle that plans anew for a dropped item, into out/sim_to_real_colour_replan.
#
# About 4 hours on a 2-core VM. One stage at a time: the recipes train on both cores (torch_threads: 2,
# whose OpenMP threads spin-wait beside another busy process), the recorders run one per core.
# Interrupted, run it again: every command below resumes (record_demo tops a store up, augment and
# evaluate skip what they did, train continues from its last checkpoint) and finished stages are
# skipped by their marker in WORK/.sim_to_real/. Logs: WORK/logs/sim_to_real/.
set -euo pipefail
main="$(cd "$(dirname "$0")/.." && pwd)"
variant=""
if [[ "${1:-}" == --colour ]]; then variant=_colour; shift; fi
work="$(cd "${1:-.}" && pwd)"
cd "$work"
mkdir -p data runs out logs/sim_to_real .sim_to_real
source "$main/tools/stages.sh"
markers=.sim_to_real
export PYTHONUNBUFFERED=1
log=logs/sim_to_real
py="python -m racer_real"

# Serve a two-stage actor as measured: TTA 16 on stage one, the least turn, stage two's pose with TTA 8.
serve_as_measured() {
  python - "$1" <<'PY'
import sys, pathlib, yaml
path = pathlib.Path(sys.argv[1]) / "backend.yaml"
data = yaml.safe_load(path.read_text())
data.update(actor_augmentations=16, actor_least_turn=True, actor_stage_two_answers="pose",
            actor_stage_two_augmentations=8)
tmp = path.with_suffix(".tmp")
tmp.write_text(yaml.safe_dump(data, sort_keys=False))
tmp.replace(path)
PY
}

demos800() {
  [[ -d data/demos800 ]] && return 0  # moved into place last: a rerun after that has nothing to do
  side_by_side "$py.record_demo --sim --task all --demos 100 --perturbations 0 --seed 0 --out data/demos400_s0" \
               "$py.record_demo --sim --task all --demos 100 --perturbations 0 --seed 1 --out data/demos400_s1"
  $py.annotate data/demos400_s0 && $py.annotate data/demos400_s1
  $py.dataset merge data/demos400_s1 --into data/demos400_s0
  mv data/demos400_s0 data/demos800
}

# The same scenes with another goal (record_demo --variation): seed 0's stores beside seed 1's.
variations_of_seed() {
  local s=$1 fv sv bv
  if [ "$s" = 0 ]; then fv=1; sv=0; bv=9; else fv=4; sv=3; bv=14; fi
  local record="$py.record_demo --sim --perturbations 0 --seed $s"
  $record --task pick_and_place_fruit --demos 100 --variation $fv --out data/cv_fruit_s$s
  $record --task put_item_on_shelf --demos 100 --variation $sv --out data/cv_shelf_s$s
  $record --task push_buttons --demos 60 --variation $bv --out data/cv_buttons_s$s
}

cv1320() {
  rm -rf data/cv1320 && cp -al data/demos800 data/cv1320  # hard links: annotate rewrites by rename
  for s in cv_fruit_s0 cv_fruit_s1 cv_shelf_s0 cv_shelf_s1 cv_buttons_s0 cv_buttons_s1; do
    $py.annotate data/$s && $py.dataset merge data/$s --into data/cv1320
  done
}

real15() {
  $py.record_demo --sim --domain real --task all --demos 15 --perturbations 3 --out data/real15
  $py.annotate data/real15
}

# Stage two on the grasp approaches (recipe $3, default actor_approach_yaw), on a copy of a finished stage one.
stage_two() {
  rm -rf "runs/$2" && cp -r "runs/$1" "runs/$2"
  $py.train data/cv1320 --out "runs/$2" --recipe "$main/training/${3:-actor_approach_yaw}.yaml" --part actor \
    --no-progress
}

# finetune_on_copy FROM SIM RECIPE OUT [STAGE_DIR...]: runs/OUT, a copy of the finished fine-tune runs/FROM
# without its actor's STAGE_DIRs, fine-tuned from runs/SIM with RECIPE: only the stages it lacks train.
finetune_on_copy() {
  local from=$1 sim=$2 recipe=$3 out=$4; shift 4
  rm -rf "runs/$out" && cp -r "runs/$from" "runs/$out"
  for stage_dir in "$@"; do rm -rf "runs/$out/actor/$stage_dir"; done
  $py.finetune --from-sim "runs/$sim" data/real15 --replay data/cv1320 --out "runs/$out" \
    --recipe "$main/training/$recipe.yaml" --part actor --no-progress
}

# 540 of demos800's demos (a store of symlinks), rolled out with ay2_pose's own mistakes.
dagger540() {
  rm -rf data/dg_src && mkdir data/dg_src && cp data/demos800/store.json data/dg_src/
  for i in $(seq 0 39) $(seq 100 199) $(seq 500 599) $(seq 200 259) $(seq 600 639) $(seq 300 399) $(seq 700 799); do
    ln -s "$work/data/demos800/$(printf episode_%06d "$i")" data/dg_src/
  done
  $py.augment data/dg_src --out data/dagger540 --candidates 0 --keep 0 --mistakes-from runs/ay2_pose --workers 2 \
    --no-progress
  $py.annotate data/dagger540
}

dg800() {
  rm -rf data/dg800 && cp -al data/demos800 data/dg800
  $py.dataset merge data/dagger540 --into data/dg800
}

export main work log markers py
export -f stage side_by_side serve_as_measured demos800 variations_of_seed cv1320 real15 stage_two finetune_on_copy \
  dagger540 dg800
echo "sim_to_real${variant}: $work (main: $main), $(nproc) cores"
stage demos800 demos800
side_by_side "stage variations_s0 variations_of_seed 0" "stage variations_s1 variations_of_seed 1"
stage cv1320 cv1320
stage actor_demos800_long $py.train data/demos800 --out runs/actor_demos800_long \
  --recipe "$main/training/actor_demos_far_long.yaml" --part actor --no-progress
stage approach_yaw2 stage_two actor_demos800_long approach_yaw2
stage ay2_pose eval 'rm -rf runs/ay2_pose && cp -r runs/approach_yaw2 runs/ay2_pose && serve_as_measured runs/ay2_pose'
# The rollouts' two workers and the real-domain recorder share the cores (none of them spin-waits).
side_by_side "stage dagger540 dagger540" "stage real15 real15"
stage dg800 dg800
# The DAgger actor: stage one on the demos and the corrections of ay2_pose's misses, then stage two.
dagger=dagger$variant sim=dagger${variant}_two pose=dg${variant:+c}_pose ft=ft${variant:-_dagger3}
stage $dagger $py.train data/dg800 --out runs/$dagger --recipe "$main/training/actor_dagger$variant.yaml" \
  --part actor --no-progress
stage $sim stage_two $dagger $sim actor_approach_yaw$variant
stage $pose eval "rm -rf runs/$pose && cp -r runs/$sim runs/$pose && serve_as_measured runs/$pose"
stage $ft $py.finetune --from-sim runs/$sim data/real15 --replay data/dagger540 --out runs/$ft \
  --recipe "$main/training/finetune_dagger.yaml" --part actor --no-progress
stage ${ft}_pose serve_as_measured runs/$ft
# From random weights: the same recipe without the sim model, so one run serves both variants.
stage scratch_dagger $py.finetune --scratch data/real15 --out runs/scratch_dagger \
  --recipe "$main/training/finetune_dagger.yaml" --part actor --no-progress
stage scratch_pose serve_as_measured runs/scratch_dagger
results=out/sim_to_real$variant
stage evaluate$variant $py.evaluate --checkpoint sim_only=runs/$pose --checkpoint scratch=runs/scratch_dagger \
  --checkpoint from_sim=runs/$ft --task all --episodes 20 --seeds 0 --goal-change-fraction 0 \
  --domain real --instructions oracle --workers 2 --out $results --json $results/result.json
cat $results/results.md
[[ -n $variant ]] || exit 0
# The colour chain's two later steps (docs/training.md, "Two refiners"): stage two half and half with the
# sim crops, then a refiner of the presses beside it, each on a copy of the run before.
stage ft_s2mix finetune_on_copy ft_colour dagger_colour_two finetune_dagger_mix_two ft_s2mix stage_two
stage dagger_colour_presses stage_two dagger_colour_two dagger_colour_presses actor_refine_presses_colour
stage ft_presses finetune_on_copy ft_s2mix dagger_colour_presses finetune_dagger_presses ft_presses
results=out/sim_to_real_colour_presses
stage evaluate_presses $py.evaluate --checkpoint mix_two=runs/ft_s2mix --checkpoint presses=runs/ft_presses \
  --task all --episodes 20 --seeds 0 --goal-change-fraction 0 --domain real --instructions oracle --workers 2 \
  --out $results --json $results/result.json
cat $results/results.md
# Each real crop's repeats told in other words (training/finetune_dagger_reworded*.yaml, docs/training.md
# "Other words"): the two refiners on ft_colour's stage one, then stage one reworded as well.
stage ft_reworded finetune_on_copy ft_colour dagger_colour_presses finetune_dagger_reworded ft_reworded stage_two
stage ft_colour_rw $py.finetune --from-sim runs/dagger_colour_two data/real15 --replay data/dagger540 \
  --out runs/ft_colour_rw --recipe "$main/training/finetune_dagger_reworded_base.yaml" --part actor --no-progress
stage ft_colour_rw_pose serve_as_measured runs/ft_colour_rw
stage ft_reworded_all finetune_on_copy ft_colour_rw dagger_colour_presses finetune_dagger_reworded ft_reworded_all \
  stage_two
results=out/sim_to_real_colour_reworded
for wording in 0 1; do
  stage evaluate_reworded_$wording $py.evaluate --checkpoint presses=runs/ft_presses \
    --checkpoint reworded=runs/ft_reworded --checkpoint reworded_all=runs/ft_reworded_all --task all --episodes 20 \
    --seeds 0 --goal-change-fraction 0 --domain real --instructions oracle --seed $wording --workers 2 \
    --out $results --json $results/result_$wording.json
done
cat $results/results.md
# The oracle that plans again for an item a miss knocked away or dropped (docs/evaluation.md): the
# three rows of the table, sim only / scratch / from sim (the reworded refiners), in both wordings.
results=out/sim_to_real_colour_replan
for wording in 0 1; do
  stage evaluate_replan_$wording $py.evaluate --checkpoint sim_only=runs/$pose \
    --checkpoint scratch=runs/scratch_dagger --checkpoint reworded=runs/ft_reworded --task all --episodes 20 \
    --seeds 0 --goal-change-fraction 0 --domain real --instructions oracle --seed $wording --workers 2 \
    --out $results --json $results/result_$wording.json
done
cat $results/results.md
