#!/usr/bin/env bash
# The ask-for-help supervisor experiment of docs/training.md ("Twice the regular recoveries"), from
# nothing to its held-out table: 120 expert demos, their ask-for-help pushes and two regular
# augmentations merged into data/aug240help (the training store and its held-out split), 20 demos of
# other scenes with both kinds of mistake in data/calib_mix (where the help bias is chosen), then one
# supervisor recipe trained on data/aug240help and scored on both.
#
#   bash tools/supervisor_help.sh [--data-only] [--recipe NAME] [--wrecks [--fruit-wrecks]] [--first-steps]
#     [WORK_DIR]
#
# --recipe: a training/NAME.yaml (default supervisor_help_double) trained into WORK/runs/NAME;
# --wrecks: also build data/wrecks (120 demos of new scenes, two ask-for-help augmentations of them,
# 20-38 min on a 2-core VM) and train with `--wrecks data/wrecks` into WORK/runs/NAME_wrecks (a recipe
# with a vision stage on ruin: its tower also learns those wrecks; the language model sees them only where the
# recipe's supervisor_wreck_repeats asks, as training/supervisor_help_wreck_words.yaml does);
# --fruit-wrecks (with --wrecks): also build 120 demos of new pick_and_place_fruit scenes (seed 4) and two
# ask-for-help augmentations of them, merged with data/wrecks into data/wrecks_fruit (fruit wrecks are the
# ones no tower caught in held-out scenes: 116 in training before, 401 with these), and train with
# `--wrecks data/wrecks_fruit`;
# --first-steps: also build data/layouts (300 demos of new scenes, seed 3, for each of the two tasks whose
# first step asks where the goal's object lies: put_item_on_shelf and pick_and_place_fruit; 10 min side by
# side) and train with `--first-steps data/layouts` (their first steps join the supervisor's samples);
# --data-only: build the stores and stop. About 45 min for the stores and 60-75 min per recipe on a
# 2-core VM. Interrupted, run it again: augment and train resume, finished stages are skipped by their
# marker in WORK/.supervisor_help/. Logs: WORK/logs/supervisor_help/. The scores land in
# WORK/out/supervisor_help/NAME_{heldout,calib}_bB.json, for the help biases 0, 2, 4 and 8, and
# NAME_shuffled_b0.json, held out with every sample shown another's image.
set -euo pipefail
main="$(cd "$(dirname "$0")/.." && pwd)"
recipe=supervisor_help_double data_only="" wrecks="" fruit_wrecks="" first_steps=""
while [[ $# -gt 0 ]]; do
  case $1 in
    --data-only) data_only=1; shift ;;
    --recipe) recipe=$2; shift 2 ;;
    --wrecks) wrecks=1; shift ;;
    --fruit-wrecks) fruit_wrecks=1; shift ;;
    --first-steps) first_steps=1; shift ;;
    -*) echo "unknown option $1 (see the header of $0)" >&2; exit 2 ;;
    *) break ;;
  esac
done
[[ -z $fruit_wrecks || -n $wrecks ]] || { echo "--fruit-wrecks adds to --wrecks: give both" >&2; exit 2; }
[[ -e "$main/training/$recipe.yaml" ]] || { echo "no recipe $main/training/$recipe.yaml" >&2; exit 2; }
work="$(cd "${1:-.}" && pwd)"
cd "$work"
mkdir -p data runs out/supervisor_help logs/supervisor_help .supervisor_help
source "$main/tools/stages.sh"
log=logs/supervisor_help markers=.supervisor_help py="python -m racer_real"
export PYTHONUNBUFFERED=1 main work log markers py
export -f stage side_by_side
help_config="$main/augmentation/ask_for_help.yaml"

# STORE = BASE with each of the other stores merged in (a copy, so BASE stays as it was).
merged() {
  local out=$1 base=$2; shift 2
  rm -rf "data/$out" && cp -a "data/$base" "data/$out"
  for other in "$@"; do $py.dataset merge "data/$other" --into "data/$out"; done
}
export -f merged

echo "supervisor_help: $work (main: $main), recipe $recipe, $(nproc) cores"
stage demos120 $py.record_demo --sim --task all --demos 30 --perturbations 0 --out data/demos120
stage help120 $py.augment data/demos120 --out data/help120 --config "$help_config" --candidates 5 --keep 1 \
  --no-progress
stage aug120 $py.augment data/demos120 --out data/aug120 --candidates 3 --keep 1 --no-progress
stage aug120s1 $py.augment data/demos120 --out data/aug120s1 --candidates 3 --keep 1 --seed 1 --no-progress
for store in help120 aug120 aug120s1; do stage annotate_$store $py.annotate data/$store; done
stage aug240help merged aug240help aug120 help120 aug120s1
# Other scenes (seed 1), never trained on: the help bias is chosen here.
stage calib_demos $py.record_demo --sim --task all --demos 5 --perturbations 0 --seed 1 --out data/calib_demos
stage calib_help $py.augment data/calib_demos --out data/calib_help --config "$help_config" --candidates 5 \
  --keep 1 --no-progress
stage calib_reg $py.augment data/calib_demos --out data/calib_reg --candidates 3 --keep 1 --seed 1 --no-progress
for store in calib_help calib_reg; do stage annotate_$store $py.annotate data/$store; done
stage calib_mix merged calib_mix calib_help calib_reg
if [[ -n $wrecks ]]; then  # new scenes (seed 2): none of them is held out
  stage wreck_demos $py.record_demo --sim --task all --demos 30 --perturbations 0 --seed 2 --out data/wreck_demos
  side_by_side "stage wreck_help0 $py.augment data/wreck_demos --out data/wreck_help0 --config $help_config \
    --candidates 5 --keep 1 --no-progress" "stage wreck_help1 $py.augment data/wreck_demos --out data/wreck_help1 \
    --config $help_config --candidates 5 --keep 1 --seed 1 --no-progress"
  for store in wreck_help0 wreck_help1; do stage annotate_$store $py.annotate data/$store; done
  stage wrecks merged wrecks wreck_help0 wreck_help1
fi
if [[ -n $fruit_wrecks ]]; then  # new fruit scenes (seed 4): none of them is held out
  stage fruit_wreck_demos $py.record_demo --sim --task pick_and_place_fruit --demos 120 --perturbations 0 --seed 4 \
    --out data/fruit_wreck_demos
  side_by_side "stage fruit_help0 $py.augment data/fruit_wreck_demos --out data/fruit_help0 --config $help_config \
    --candidates 5 --keep 1 --no-progress" "stage fruit_help1 $py.augment data/fruit_wreck_demos \
    --out data/fruit_help1 --config $help_config --candidates 5 --keep 1 --seed 1 --no-progress"
  for store in fruit_help0 fruit_help1; do stage annotate_$store $py.annotate data/$store; done
  stage wrecks_fruit merged wrecks_fruit wrecks fruit_help0 fruit_help1
fi
if [[ -n $first_steps ]]; then  # new scenes (seed 3), first steps wanted: none of them is held out
  side_by_side "stage layouts_shelf $py.record_demo --sim --task put_item_on_shelf --demos 300 --perturbations 0 \
    --seed 3 --out data/layouts_shelf" "stage layouts_fruit $py.record_demo --sim --task pick_and_place_fruit \
    --demos 300 --perturbations 0 --seed 3 --out data/layouts_fruit"
  for store in layouts_shelf layouts_fruit; do stage annotate_$store $py.annotate data/$store; done
  stage layouts merged layouts layouts_shelf layouts_fruit
fi
[[ -z $data_only ]] || exit 0

run=$recipe${wrecks:+_wrecks}${fruit_wrecks:+_fruit}${first_steps:+_first}
wreck_store=data/wrecks${fruit_wrecks:+_fruit}
stage train_$run $py.train data/aug240help --out runs/$run --recipe "$main/training/$recipe.yaml" \
  --part supervisor --no-progress ${wrecks:+--wrecks $wreck_store} ${first_steps:+--first-steps data/layouts}
biases="0 2 4 8"  # 8: a precise detector's calls stay rare well past 4 (supervisor_help_change)
for bias in $biases; do
  stage calib_${run}_b$bias $py.training.heldout runs/$run data/calib_mix --split all --help-bias $bias \
    --no-progress --json out/supervisor_help/${run}_calib_b$bias.json
  stage heldout_${run}_b$bias $py.training.heldout runs/$run data/aug240help --help-bias $bias \
    --no-progress --json out/supervisor_help/${run}_heldout_b$bias.json
done
# Does it read the image? The same held-out split with every sample given another's image.
stage shuffled_${run} $py.training.heldout runs/$run data/aug240help --images shuffled --no-progress \
  --json out/supervisor_help/${run}_shuffled_b0.json
# The rule fixed before scoring (docs/training.md): the smallest bias whose calibration recall reaches
# 95%, else the largest whose calibration false-help rate stays at or under 3%.
python - "$run" $biases <<'PY'
import json, sys
recipe, biases = sys.argv[1], [int(b) for b in sys.argv[2:]]
def scores(split, bias):
    with open(f"out/supervisor_help/{recipe}_{split}_b{bias}.json") as f:
        return json.load(f)["metrics"]["all"]
calib = {bias: scores("calib", bias) for bias in biases}
reaching = [b for b, m in calib.items() if m["ask_for_help_recall"] >= 0.95]
quiet = [b for b, m in calib.items() if m["false_help_rate"] <= 0.03]
chosen = min(reaching) if reaching else max(quiet, default=0)
print(f"| {recipe} | split | help bias | agreement | assessment | help recall | false help |")
print("|---|---|---|---|---|---|---|")
for split, bias in [(s, b) for s in ("calib", "heldout") for b in biases] + [("shuffled", 0)]:
    m = scores(split, bias)
    mark = " (chosen)" if bias == chosen and split != "shuffled" else ""
    print(f"| | {split} | {bias}{mark} | {m['instruction_agreement']:.1%} | {m['assessment_accuracy']:.1%} | "
          f"{m['ask_for_help_recall']:.1%} of {m['catastrophic_samples']} | {m['false_help_rate']:.1%} |")
PY
