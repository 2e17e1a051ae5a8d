# The Drake twin of the real station: a Panda on the table edge, a D455 in front facing it.
# Schema: racer_real.station.scenario.Scenario (unknown keys are errors).
random_seed: 0
plant:
  time_step: 0.004
  discrete_contact_approximation: sap
  contact_model: point
camera:
  xyz: [1.30, 0.0, 0.58]        # metres, base frame
  rpy_deg: [-119.5, 0.0, 90.0]  # looks at (0.45, 0, 0.10)
  serial: sim-d455
bounds:
  lower: [0.15, -0.45, -0.02]
  upper: [0.85, 0.45, 0.68]
