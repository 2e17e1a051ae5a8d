"""`python -m racer_real.calibrate`: the command's entry point (the code lives in racer_real.calibration)."""

from racer_real.calibration.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
