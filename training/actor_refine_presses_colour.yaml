# actor_approach_yaw_colour with a second refiner beside its stage two: `stage_two_closed`, for the
# moves of an empty closed gripper (`refine_closed_below_width_m`: the button presses, fingers 0-2 mm
# apart; a held object's carries stay stage one's). One stage two refining approaches and closed
# moves took the presses (buttons 12 -> 18 of 20) but lost the approaches' yaw (fruit 7 -> 4, shelf
# 8 -> 3; actor_refine_closed_colour.yaml); a refiner of its own leaves stage two's crops as they were.
# It trains on its 1855 presses of data/cv1320 and on the 966 approaches (refine_closed_moves needs
# refine_open_approaches_m), which it never answers: stage two answers an open gripper.
# Stage one and stage two are actor_approach_yaw_colour's, so a copy of that checkpoint trains only
# the new refiner:
#   cp -r runs/dagger_colour_two runs/dagger_colour_presses
#   python -m racer_real.train data/cv1320 --out runs/dagger_colour_presses \
#       --recipe training/actor_refine_presses_colour.yaml --part actor
name: actor_refine_presses_colour
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true
  language_film: true
  rotation_crop_px: 16
  train:
    steps: 9500
    warmup_steps: 200
    checkpoint_every: 400
    colour_brightness: 0.25             # each sample's colours x U(0.75, 1.25): the room's light
    colour_saturation: 0.3              # saturation x U(0.7, 1.3): the camera's colour processing
    colour_hue_deg: 15.0                # hue turned by up to 15 degrees
    colour_channel_gain: 0.1            # R, G, B each x U(0.9, 1.1): a white-balance cast
  stage_two:
    name: tiny_approach_yaw
    views: [top, front, left]
    image_size_px: 48                     # 5 mm pixels over the 24 cm cube
    bounds_lower: [-0.12, -0.12, -0.12]   # relative to stage one's position
    bounds_upper: [0.12, 0.12, 0.12]
    voxel_m: 0.005
    max_points: 8000
    rotation_bins_centred: true
    local_rotation_features: true
    language_film: true
    rotation_crop_px: 32                  # 16 cm of every view around the target
    refine_open_approaches_m: 0.08        # = far_target_m: an open gripper's approaches only
    refine_max_tilt_deg: 30               # ... to a top-down grasp (not the drawer handle's side grasp)
    train:
      steps: 2400
      warmup_steps: 100
      checkpoint_every: 400
      augment_xyz_fraction: 0.1           # +/- 2.4 cm around the label: stands in for stage one's error
      augment_yaw_deg: 45.0
      colour_brightness: 0.25             # each sample's colours x U(0.75, 1.25): the room's light
      colour_saturation: 0.3              # saturation x U(0.7, 1.3): the camera's colour processing
      colour_hue_deg: 15.0                # hue turned by up to 15 degrees
      colour_channel_gain: 0.1            # R, G, B each x U(0.9, 1.1): a white-balance cast
  stage_two_closed:
    name: tiny_presses
    views: [top, front, left]
    image_size_px: 48                     # 5 mm pixels over the 24 cm cube
    bounds_lower: [-0.12, -0.12, -0.12]   # relative to stage one's position
    bounds_upper: [0.12, 0.12, 0.12]
    voxel_m: 0.005
    max_points: 8000
    rotation_bins_centred: true
    local_rotation_features: true
    language_film: true
    rotation_crop_px: 32
    refine_open_approaches_m: 0.08        # trains on the approaches too (answered by stage two)
    refine_max_tilt_deg: 30
    refine_closed_moves: true
    refine_closed_below_width_m: 0.005    # an empty gripper's presses, not a held object's carries
    train:
      steps: 2500                         # ~7 passes over its 2821 crops
      warmup_steps: 100
      checkpoint_every: 400
      augment_xyz_fraction: 0.1
      augment_yaw_deg: 45.0
      colour_brightness: 0.25
      colour_saturation: 0.3
      colour_hue_deg: 15.0
      colour_channel_gain: 0.1
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert]
balance_tasks: true
far_target_repeats: 3
far_target_m: 0.08
validation_fraction: 0.1
validate_every: 1750
validation_samples: 48
torch_threads: 2
seed: 0
