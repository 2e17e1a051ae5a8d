# Serve with: python -m racer_real.serve --checkpoint /work/runs/racer_sim
kind: racer
actor: actor
supervisor: supervisor
device: auto
