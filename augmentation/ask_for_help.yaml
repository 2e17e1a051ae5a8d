# Mistakes well beyond the paper's, to provoke scenes no recovery can fix (objects knocked over or
# off the table, fixtures shoved): the ask-for-help examples the supervisor needs, which the
# paper's distributions (default config) almost never produce. Most mistakes are pushes: the hand
# drives straight through a scene object (collision checks off) and 6-20 cm past its centre.
# Augment the same demos as the regular augmentation into a store of its own, then merge it into
# the training store (the episode families stay the same, so the validation split does too):
#   python -m racer_real.augment data/demos120 --out data/help120 --config augmentation/ask_for_help.yaml \
#       --candidates 6 --keep 1
#   python -m racer_real.annotate data/help120
#   python -m racer_real.dataset merge data/help120 --into data/aug120
perturbation:
  alignment_translation: {sigma: 0.08, lower: 0.06, upper: 0.20}
  alignment_in_plane_probability: 0.0      # 3-D: mistakes that also dive into the scene
  alignment_mode_weights: [0.0, 1.0, 0.0]  # translation only
  grasp_translation: {sigma: 0.33, lower: 0.06, upper: 0.12}
  grasp_plane_probability: 1.0
  push_probability: 0.7
keep_catastrophic_per_keyframe: 2
