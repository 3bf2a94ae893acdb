#!/usr/bin/env python3
"""The cost of driving a run from Python: `dem run`'s stepping speed beside the
same scene's `Simulation.run(file=...)` from the `dem` module, and beside the same
run with a callback every N steps that copies the positions, in ABBA order (CLI,
Python, Python, CLI per repetition, and the callback run beside each), which
cancels this machine's slow drift. Prints each one's mean steps per second and
the callback's cost per call.

    pip install ./python
    cargo build --release -p dem-cli
    python3 bench/python_overhead.py data/scenes/silica_sphere.toml [REPS] [EVERY]

Both time the run loop alone (the packing is not in it), with every core.
"""
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time

import dem

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEM = os.environ.get("DEM_BIN", str(ROOT / "target" / "release" / "dem"))


def cli(scene, out):
    r = subprocess.run([DEM, "run", scene, "-o", out], check=True, capture_output=True, text=True)
    return float(re.search(r"^speed\s+([0-9.e+]+)", r.stdout, re.M).group(1))


def python(scene, out, every=None):
    sim = dem.Scene.load(scene, output=out).build()
    kept = []
    inside = [0.0]

    def cb(f):
        t = time.perf_counter()
        kept.append(f.positions)
        inside[0] += time.perf_counter() - t

    t0 = time.perf_counter()
    end = sim.run(file=out, every=every, callback=cb if every else None)
    seconds = time.perf_counter() - t0
    return end.step / seconds, len(kept), inside[0]


# A 500-element sphere under a held pressure, 2 000 steps (0.3 ms each): the
# pause itself (handing the state to Python and back) against its steps.
SMALL = """
[domain.packing]
diameter = 0.01
n = 500
seed = 2
[material]
young = 129e9
r_tilde = 0.6
poisson = 0.3
density = 3235.294
[loading]
pressure = [[0.0, 0.0], [2.0e-5, 5.0e8], [1.0, 5.0e8]]
[solver]
steps = 2000
damping = "local_non_viscous"
[output]
frames = 2
"""


def pause_cost(reps):
    """Seconds per pause: an empty callback every step against none."""
    scene = dem.Scene.from_str(SMALL, path="small.toml")
    t = {True: [], False: []}
    for _ in range(reps):
        for called in [False, True, True, False]:
            sim = scene.build()
            t0 = time.perf_counter()
            if called:
                sim.run(every=1, callback=lambda f: None)
            else:
                sim.run()
            t[called].append(time.perf_counter() - t0)
    steps = sim.step
    per_step = sum(t[False]) / len(t[False]) / steps
    return (sum(t[True]) / len(t[True]) - sum(t[False]) / len(t[False])) / steps, per_step


def main(scene, reps=2, every=100):
    speeds = {"dem run": [], "Simulation.run": [], f"callback every {every}": []}
    calls, copies = 0, []
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "r.h5")
        for _ in range(reps):
            for who in ["cli", "py", "py", "cli"]:
                if who == "cli":
                    speeds["dem run"].append(cli(scene, out))
                else:
                    speeds["Simulation.run"].append(python(scene, out)[0])
                    s, calls, inside = python(scene, out, every)
                    speeds[f"callback every {every}"].append(s)
                    copies.append(inside / max(calls, 1))
    mean = {k: sum(v) / len(v) for k, v in speeds.items()}
    for k, v in speeds.items():
        print(f"{k:>20}: mean {mean[k]:8.1f} steps/s [{' '.join(f'{x:.1f}' for x in v)}]")
    base = mean["dem run"]
    print(f"Simulation.run / dem run: {mean['Simulation.run'] / base:.4f}")
    cost = 1 / mean[f"callback every {every}"] - 1 / mean["Simulation.run"]
    print(f"callback every {every} steps, from the speeds: {cost * every * 1e3:.3f} ms per call ({calls} calls a run)")
    print(f"  of which inside it (the copy of the positions): {1e3 * sum(copies) / len(copies):.3f} ms per call")
    pause, step = pause_cost(reps)
    print(f"the pause itself (an empty callback every step, 500 elements): {pause * 1e6:.1f} us per call, a step {step * 1e6:.1f} us")


if __name__ == "__main__":
    main(sys.argv[1], *(int(a) for a in sys.argv[2:]))
