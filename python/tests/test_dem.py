"""The Python module against the CLI and against physics: the same run files bit
for bit, views in place, state set between runs, exceptions, cancellation, the
GIL released during a run.

    pip install ./python[test] && pytest python/tests

The CLI is `target/release/dem` (or $DEM_BIN); examples/same_run.py compares
two run files.
"""
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import h5py
import numpy as np
import pytest

import dem

ROOT = pathlib.Path(__file__).resolve().parents[2]
DEM = os.environ.get("DEM_BIN", str(ROOT / "target" / "release" / "dem"))
LAW = ROOT / "data" / "materials" / "silica.toml"

ELASTIC = """
[domain.packing]
shape = "sphere"
diameter = 0.1
n = {n}
chi = 0.25
volume_fraction = 0.68
coordination = 13.2
seed = 1
[material]
young = 129e9
r_tilde = 0.6
poisson = 0.3
density = 3235.294
[loading]
pressure = [[0.0, 0.0], [2.0e-5, 1.0e9], [3.0e-5, 1.0e9]]
[solver]
duration = {duration}
damping = "local_non_viscous"
damping_coefficient = 0.7
[output]
file = "elastic.h5"
frames = 5
series_every = 10
fields = ["position", "velocity", "force"]
"""

# The main job (data/scenes/silica_sphere.toml) on 2 000 elements, its schedule
# ten times faster: loaded to 25 GPa and back, every element densified.
DENSIFYING = """
[domain.packing]
shape = "sphere"
diameter = 0.1
n = 2000
chi = 0.25
volume_fraction = 0.68
coordination = 13.2
seed = 1
[material]
young_macro = 72.0e9
poisson_macro = 0.17
density = 3235.294
[loading]
pressure = [[0.0, 0.0], [3.0e-5, 25.0e9], [5.0e-5, 0.0], [6.0e-5, 0.0]]
[solver]
duration = 6.0e-5
damping = "local_non_viscous"
damping_coefficient = 0.7
[virial]
volume = "shape_corrected"
[densification]
law = "{law}"
[output]
file = "densifying.h5"
frames = 12
series_every = 20
fields = ["position", "pressure"]
"""


def write(tmp, name, text):
    p = tmp / name
    p.write_text(text)
    return p


def cli(*args):
    subprocess.run([DEM, *map(str, args)], check=True, capture_output=True)


def same_run(a, b):
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "same_run.py"), str(a), str(b)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stdout + r.stderr


def elastic(tmp, n=500, duration=1.0e-4):
    return write(tmp, "elastic.toml", ELASTIC.format(n=n, duration=duration))


@pytest.mark.parametrize("which", ["elastic", "densifying"])
def test_a_scene_run_from_python_is_bitwise_dem_run(tmp_path, which):
    scene = (
        elastic(tmp_path, n=2000, duration=6.0e-5)
        if which == "elastic"
        else write(tmp_path, "densifying.toml", DENSIFYING.format(law=LAW))
    )
    cli("run", scene, "-o", tmp_path / "cli.h5")
    end = dem.Scene.load(str(scene), output=str(tmp_path / "py.h5")).run()
    assert not end.interrupted and end.step > 100
    same_run(tmp_path / "cli.h5", tmp_path / "py.h5")
    if which == "densifying":
        # The law's permanent volume change after a cycle to 25 GPa: 17.4 %.
        assert abs(end.last["volume_change"] + 0.174) < 0.01, end.last


def test_views_are_the_state_in_place_and_read_only(tmp_path):
    sim = dem.Scene.load(str(elastic(tmp_path))).build()
    n = len(sim)
    x = sim.positions
    q = sim.orientations
    assert x.shape == (n, 3) and q.shape == (n, 4) and sim.forces.shape == (n, 3)
    assert x.base is sim and not x.flags.writeable
    # Every element starts unrotated: the identity is (0, 0, 0, 1), scalar last.
    assert np.array_equal(q, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))
    with pytest.raises(ValueError):
        x[0, 0] = 1.0
    before = x.copy()
    sim.advance(30)
    # The same memory shows the new state: the pressure moved the surface in.
    assert np.shares_memory(x, sim.positions)
    assert not np.array_equal(x, before)
    r = np.linalg.norm(x, axis=1).max()
    assert r < np.linalg.norm(before, axis=1).max()


def test_a_run_in_pieces_is_the_run_in_one_go(tmp_path):
    a = dem.Scene.load(str(elastic(tmp_path))).build()
    b = dem.Scene.load(str(elastic(tmp_path))).build()
    a.advance(120)
    steps = [s.step for s in b.frames(every=7, until=120)]
    assert steps == list(range(7, 120, 7)) + [120]
    for name in ["positions", "velocities", "orientations", "angular_velocities", "forces"]:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_a_uniform_velocity_translates_the_sample_rigidly(tmp_path):
    scene = ELASTIC.format(n=500, duration=1e-5).replace(
        "pressure = [[0.0, 0.0], [2.0e-5, 1.0e9], [3.0e-5, 1.0e9]]", ""
    )
    scene = scene.replace('damping = "local_non_viscous"\ndamping_coefficient = 0.7\n', "")
    sim = dem.Scene.from_str(scene, path=str(tmp_path / "free.toml")).build()
    v = np.array([0.3, -0.2, 0.1])
    x0 = sim.positions.copy()
    sim.velocities = np.tile(v, (len(sim), 1))
    kinetic = 0.5 * sim.masses.sum() * v @ v
    row = sim.observe()
    assert abs(row["kinetic_energy"] - kinetic) < 1e-12 * kinetic
    sim.advance(100)
    moved = sim.positions - x0
    assert np.abs(moved - v * sim.time).max() < 1e-12 * 0.1
    assert abs(sim.observe()["energy_imbalance"]) < 1e-9


def test_bad_state_and_bad_scenes_raise_value_errors_that_say_where(tmp_path):
    sim = dem.Scene.load(str(elastic(tmp_path))).build()
    with pytest.raises(ValueError, match=r"velocity: an array of shape \(3, 3\)"):
        sim.velocities = np.zeros((3, 3))
    bad = np.zeros((len(sim), 3))
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="velocity.*element 4"):
        sim.velocities = bad
    with pytest.raises(ValueError, match="unit quaternions"):
        sim.orientations = np.zeros((len(sim), 4))
    text = ELASTIC.format(n=500, duration=1e-5).replace("poisson = 0.3", "poisson = 0.7")
    path = tmp_path / "bad.toml"
    with pytest.raises(dem.SceneError, match=r"bad.toml:\d+:\d+.*poisson") as e:
        dem.Scene.from_str(text, path=str(path))
    assert isinstance(e.value, ValueError)
    with pytest.raises(dem.SceneError, match="unknown field `bogus`"):
        dem.Scene.from_str(text.replace("[material]", "[material]\nbogus = 1"), path=str(path))


def test_an_unstable_run_raises_its_own_exception_with_the_step(tmp_path):
    text = ELASTIC.format(n=500, duration=3e-5).replace(
        "[solver]", "[solver]\ndt = 2e-6\nforce_dt = true"
    )
    sim = dem.Scene.from_str(text, path=str(tmp_path / "unstable.toml")).build()
    with pytest.raises(dem.InstabilityError, match="step") as e:
        sim.run(until=200)
    assert isinstance(e.value, RuntimeError)


def test_a_callback_sees_every_nth_step_and_changes_nothing_of_the_file(tmp_path):
    scene = str(elastic(tmp_path))
    dem.Scene.load(scene, output=str(tmp_path / "plain.h5")).run()
    sim = dem.Scene.load(scene).build()
    seen = []

    def callback(frame):
        seen.append((frame.step, frame.positions[0].copy()))
        # The simulation is held by its run: the state is the frame's.
        with pytest.raises(RuntimeError):
            sim.positions

    end = sim.run(file=str(tmp_path / "called.h5"), every=25, callback=callback)
    assert [s for s, _ in seen] == list(range(25, end.step + 1, 25))
    same_run(tmp_path / "plain.h5", tmp_path / "called.h5")
    kept = []
    sim2 = dem.Scene.load(scene).build()
    sim2.run(until=50, every=50, callback=kept.append)
    with pytest.raises(RuntimeError, match="during its callback only"):
        kept[0].positions


def test_an_exception_in_a_callback_stops_the_run_cleanly(tmp_path):
    sim = dem.Scene.load(str(elastic(tmp_path))).build()

    def callback(frame):
        if frame.step == 40:
            raise ArithmeticError("enough")

    with pytest.raises(ArithmeticError, match="enough"):
        sim.run(file=str(tmp_path / "stopped.h5"), every=20, callback=callback)
    assert sim.step == 40
    with h5py.File(tmp_path / "stopped.h5") as f:
        assert f["checkpoint"].attrs["step"] == 40


def test_ctrl_c_stops_a_run_resumably_and_the_resume_is_bitwise(tmp_path):
    # 3 000 steps of 2 000 elements, 2 to 5 s here: the signal comes at 0.2 s.
    scene = elastic(tmp_path, n=2000, duration=1.5e-3)
    cli("run", scene, "-o", tmp_path / "whole.h5")
    sim = dem.Scene.load(str(scene), output=str(tmp_path / "cut.h5")).build()
    threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        sim.run(file=str(tmp_path / "cut.h5"))
    assert time.perf_counter() - t0 < 5.0
    assert 0 < sim.step < sim.total_steps
    cli("run", scene, "-o", tmp_path / "cut.h5", "--resume")
    same_run(tmp_path / "whole.h5", tmp_path / "cut.h5")


def test_a_run_releases_the_gil(tmp_path):
    sim = dem.Scene.load(str(elastic(tmp_path, n=2000, duration=3e-4))).build()
    ticks = 0
    done = threading.Event()

    def count():
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    t0 = time.perf_counter()
    sim.run()
    seconds = time.perf_counter() - t0
    done.set()
    t.join()
    # A thread holding the GIL for the run would leave the counter at a few
    # ticks; released, it ticks about every millisecond.
    assert seconds > 0.2 and ticks > 0.2 * seconds * 1000, (ticks, seconds)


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
steps = 300
damping = "local_non_viscous"
damping_coefficient = 0.7
"""


def test_a_simulation_built_in_code_is_the_scenes_bit_for_bit(tmp_path):
    scene = dem.Scene.from_str(SMALL, path=str(tmp_path / "small.toml")).build()
    sample = dem.Sample.pack(500, 0.01, seed=2)
    assert len(sample) == len(scene) and sample.bonds == scene.bonds
    sim = dem.Simulation(
        sample,
        dem.Material(129e9, 0.6, 0.3, 3235.294),
        pressure=[[0.0, 0.0], [2.0e-5, 5.0e8], [1.0, 5.0e8]],
        damping=0.7,
        steps=300,
    )
    assert sim.dt == scene.dt and sim.total_steps == 300
    scene.run()
    sim.run(file=str(tmp_path / "code.h5"))
    for name in ["positions", "velocities", "orientations", "forces"]:
        assert np.array_equal(getattr(sim, name), getattr(scene, name)), name
    with h5py.File(tmp_path / "code.h5") as f:
        assert f["series/pressure"][-1] == sim.observe()["pressure"]
        assert np.array_equal(f["frames"][sorted(f["frames"], key=int)[-1]]["position"][:], sim.positions)


def test_a_listed_bond_oscillates_at_its_axial_frequency():
    # Two elements of radius r, one beam of E S / l along x: the stretch is
    # (v / w) sin(w t), w^2 = k / (m / 2), crossing zero again at t = pi / w.
    r, l, young, r_tilde, density = 5e-4, 1e-3, 129e9, 0.6, 3235.294
    sample = dem.Sample.from_arrays(np.array([[0.0, 0, 0], [l, 0, 0]]), [r, r], [[0, 1]])
    mass = density * 4 / 3 * np.pi * r**3
    k = young * np.pi * (r_tilde * r) ** 2 / l
    w = np.sqrt(k / (mass / 2))
    dt = 2 * np.pi / w / 400
    sim = dem.Simulation(sample, dem.Material(young, r_tilde, 0.3, density), dt=dt)
    v = 0.01
    sim.velocities = np.array([[0.0, 0, 0], [v, 0, 0]])
    crossed = None
    for s in sim.frames(every=1, until=400):
        x = s.positions
        stretch = x[1, 0] - x[0, 0] - l
        if crossed is None and s.step > 10 and stretch < 0:
            crossed = s.time
        # Momentum m v along x, held to round-off.
        p = mass * s.velocities[:, 0].sum()
        assert abs(p - mass * v) < 1e-12 * mass * v
    assert abs(crossed - np.pi / w) <= 1.5 * dt, (crossed, np.pi / w, dt)
    assert abs(sim.observe()["energy_imbalance"]) < 1e-6


def test_materials_and_samples_refuse_bad_values():
    with pytest.raises(ValueError, match="r_tilde"):
        dem.Material(129e9, 1.5, 0.3, 3000.0)
    with pytest.raises(ValueError, match="positions: an array of shape"):
        dem.Sample.from_arrays(np.zeros((2, 2)), [1e-3, 1e-3], [[0, 1]])
    sample = dem.Sample.from_arrays(np.array([[0.0, 0, 0], [1e-3, 0, 0]]), [5e-4, 5e-4], [[0, 1]])
    with pytest.raises(ValueError, match="pressure"):
        dem.Simulation(sample, dem.Material.table_i(), pressure=[[1.0, 0.0], [0.5, 1e8]])
    assert dem.Material.silica().young > 0 and dem.Material.table_i().young == 129e9
