"""Station benchmark: real-time factor of an expert pick-and-place episode (no rendering), time per
848x480 RGB-D observation, IK and trajectory-generation time. Medians over repeats; the baseline
in the same run is the same episode at a 2 ms step (DESIGN.md's measured point), and the
noise-free render for observations.

    python bench/station.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import os
import platform
import time

import numpy as np

from racer_real.station import DrakeStation, load_scenario
from racer_real.station.motion import time_parameterize
from racer_real.tasks.scene import top_down_grasp


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.node()} | {cpu} | {os.cpu_count()} cores | {platform.python_version()}"


def episode_rtf(station: DrakeStation, seed: int) -> tuple[float, bool]:
    station.reset(seed=seed, variation=seed % 6)
    sim0, wall0 = station.time, time.perf_counter()
    for waypoint in station.expert_keyframes():
        station.arm.execute(waypoint)
    return (station.time - sim0) / (time.perf_counter() - wall0), station.task_success()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rows = []
    base = load_scenario()
    for step in (0.004, 0.002):
        plant = copy.copy(base.plant)  # MultibodyPlantConfig is Drake's own config type, not a dataclass
        plant.time_step = step
        scenario = dataclasses.replace(base, plant=plant)
        station = DrakeStation(scenario, task="pick_and_place_fruit", seed=0)
        results = [episode_rtf(station, s) for s in range(args.repeats)]
        rtf = [r for r, _ in results]
        ok = sum(s for _, s in results)
        rows.append((f"pick-and-place episode RTF, {step * 1000:.0f} ms step", np.median(rtf), "x real time",
                     f"{ok}/{len(results)} succeeded"))

    station = DrakeStation(base, task="pick_and_place_fruit", seed=0)
    station.observe()  # the first render pays VTK's start-up
    obs_s, ideal_s = [], []
    for _ in range(args.repeats * 2):
        station.advance(0.004)  # a new state: Drake caches port values, so an unchanged scene never re-renders
        t0 = time.perf_counter()
        station.observe()
        obs_s.append(time.perf_counter() - t0)
        station.advance(0.004)
        t0 = time.perf_counter()
        station.camera.render_ideal()
        ideal_s.append(time.perf_counter() - t0)
    rows.append(("RGB-D observation 848x480 (render + D455 noise + state)", 1000 * np.median(obs_s), "ms",
                 f"render only {1000 * np.median(ideal_s):.0f} ms"))

    kin = station.kinematics
    rng = np.random.default_rng(0)
    ik_s, traj_s = [], []
    for _ in range(20 * args.repeats):
        X = top_down_grasp(np.array([rng.uniform(0.35, 0.6), rng.uniform(-0.25, 0.25), rng.uniform(0.05, 0.35)]),
                           rng.uniform(-1.0, 1.0))
        t0 = time.perf_counter()
        q = kin.ik(X, kin.dynamics.home_q)
        ik_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        d = kin.dynamics
        time_parameterize([d.home_q, q], 0.35 * d.velocity, 0.25 * d.acceleration, 0.1 * d.jerk)
        traj_s.append(time.perf_counter() - t0)
    rows.append(("IK (SNOPT, one pose)", 1000 * np.median(ik_s), "ms", f"p90 {1000 * np.percentile(ik_s, 90):.1f} ms"))
    rows.append(("ruckig joint trajectory (one motion)", 1000 * np.median(traj_s), "ms",
                 f"p90 {1000 * np.percentile(traj_s, 90):.2f} ms"))

    print(f"machine: {machine()}")
    print(f"{'measure':<58} {'median':>9}  unit          note")
    for name, value, unit, note in rows:
        print(f"{name:<58} {value:>9.2f}  {unit:<13} {note}")


if __name__ == "__main__":
    main()
