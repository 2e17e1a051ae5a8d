# Mistakes well beyond the paper's, to provoke scenes no recovery can fix (objects knocked over or
# off the table, fixtures shoved): the ask-for-help examples the supervisor needs, which the
# paper's distributions (default config) almost never produce. Merge the stored catastrophic
# episodes into the training store with the regular augmentation.
#   python -m racer_real.augment data/demos60 --out data/aug_help --config augmentation/ask_for_help.yaml \
#       --candidates 6 --keep 1
perturbation:
  alignment_translation: {sigma: 0.08, lower: 0.06, upper: 0.20}
  alignment_in_plane_probability: 0.0      # 3-D: mistakes that also dive into the scene
  alignment_mode_weights: [0.0, 1.0, 0.0]  # translation only
  grasp_translation: {sigma: 0.33, lower: 0.06, upper: 0.12}
  grasp_plane_probability: 1.0
keep_catastrophic_per_keyframe: 2
