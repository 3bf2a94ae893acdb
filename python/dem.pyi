"""Bonded discrete elements for brittle continua: scenes and simulations from
Python, the state as numpy views (docs/python.md)."""

from os import PathLike
from typing import Callable, Iterator, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, PathLike]
_Array = npt.NDArray[np.float64]

class SceneError(ValueError):
    """A scene, material, calibration or domain file that cannot be used: the
    message says what, where (file:line:column and key) and what is allowed."""

class InstabilityError(RuntimeError):
    """The run went unstable: the message gives the step, the element and the
    quantity."""

class OutputError(OSError):
    """A run file that could not be written."""

class Scene:
    """A scene file resolved: every check `dem run` makes is made here."""

    @staticmethod
    def load(path: _Path, output: Optional[_Path] = None) -> Scene:
        """Reads and resolves the scene file; `output` overrides `output.file`."""
    @staticmethod
    def from_str(text: str, path: _Path = "scene.toml", output: Optional[_Path] = None) -> Scene:
        """Resolves scene text as if it were the file `path`."""
    @property
    def path(self) -> str: ...
    @property
    def text(self) -> str: ...
    @property
    def output(self) -> str:
        """The run file the scene writes."""
    def build(self, threads: Optional[int] = None) -> Simulation:
        """Packs (or reads) the sample and builds the simulation at step 0."""
    def run(self, output: Optional[_Path] = None, threads: Optional[int] = None) -> RunEnd:
        """The whole run as `dem run` does it, into the scene's run file (the
        same file bit for bit)."""

class Material:
    """The bond material: the beams' Young's modulus (Pa), radius ratio,
    Poisson's ratio, the elements' density (kg/m^3), the surface bonds' factor."""

    def __init__(
        self, young: float, r_tilde: float, poisson: float, density: float, skin: float = 1.5
    ) -> None: ...
    @staticmethod
    def silica() -> Material:
        """Silica as `dem run` gives it (72 GPa, 0.17 through the shipped calibration)."""
    @staticmethod
    def table_i() -> Material:
        """Jebahi et al.'s Table I bond parameters."""
    young: float
    r_tilde: float
    poisson: float
    density: float
    skin: float

class Sample:
    """Elements and their bonds."""

    @staticmethod
    def pack(n: int, diameter: float, seed: int = 1) -> Sample:
        """A packed, bonded sphere with a scene's packing defaults."""
    @staticmethod
    def read(path: _Path) -> Sample:
        """The sample of a domain file (`dem pack`)."""
    @staticmethod
    def from_arrays(positions: _Array, radii: list, pairs: list) -> Sample:
        """Listed elements and bonds; rest lengths are the centres' distances."""
    def __len__(self) -> int: ...
    @property
    def bonds(self) -> int: ...
    @property
    def positions(self) -> _Array: ...
    @property
    def radii(self) -> _Array: ...
    @property
    def pairs(self) -> npt.NDArray[np.uint32]: ...
    @property
    def boundary(self) -> npt.NDArray[np.bool_]: ...

class RunEnd:
    """Where a run ended."""

    step: int
    interrupted: bool
    equilibrium: bool
    last: Optional[dict]
    """The last series row output, named as the run file's series."""

class Frame:
    """The state at a callback; its arrays are copies, readable during the
    callback only (RuntimeError after)."""

    step: int
    time: float
    @property
    def positions(self) -> _Array: ...
    @property
    def velocities(self) -> _Array: ...
    @property
    def orientations(self) -> _Array:
        """(n, 4) unit quaternions x, y, z, w (scalar last)."""
    @property
    def angular_velocities(self) -> _Array: ...
    @property
    def forces(self) -> _Array: ...
    @property
    def torques(self) -> _Array: ...
    @property
    def permanent_strain(self) -> Optional[_Array]: ...
    def energies(self) -> dict: ...

class Simulation:
    """A simulation stepped from Python. The state properties are read-only
    numpy views of the simulation's own arrays (base: the simulation), valid for
    its life; assigning one sets the state between runs."""

    def __init__(
        self,
        sample: Sample,
        material: Material,
        *,
        pressure: Optional[list] = None,
        damping: Optional[float] = None,
        safety: Optional[float] = None,
        dt: Optional[float] = None,
        steps: Optional[int] = None,
        duration: Optional[float] = None,
        frames: int = 20,
        series: int = 1000,
        threads: Optional[int] = None,
    ) -> None:
        """A simulation built in code (what a scene with the same settings builds)."""

    @property
    def step(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def total_steps(self) -> Optional[int]: ...
    @property
    def output(self) -> Optional[str]: ...
    @property
    def bonds(self) -> int: ...
    def __len__(self) -> int: ...
    positions: _Array
    """(n, 3) centres (m)."""
    velocities: _Array
    """(n, 3) velocities (m/s)."""
    orientations: _Array
    """(n, 4) unit quaternions x, y, z, w (scalar last; the run file writes w, x, y, z)."""
    angular_velocities: _Array
    """(n, 3) angular velocities in the world frame (rad/s)."""
    @property
    def forces(self) -> _Array:
        """(n, 3) net forces at the current state (N)."""
    @property
    def torques(self) -> _Array:
        """(n, 3) net torques (N m)."""
    @property
    def radii(self) -> _Array: ...
    @property
    def masses(self) -> _Array: ...
    @property
    def permanent_strain(self) -> Optional[_Array]:
        """The densification's permanent volumetric strain per element, or None."""
    def observe(self) -> dict:
        """The scalar observation of the current state (a series row)."""
    def advance(self, steps: int) -> RunEnd:
        """Steps on, no file; the energy balance is checked at the end."""
    def run(
        self,
        until: Optional[int] = None,
        file: Optional[_Path] = None,
        every: Optional[int] = None,
        callback: Optional[Callable[[Frame], object]] = None,
    ) -> RunEnd:
        """Runs to `until` (default: the scene's end) as `dem run` does, into
        `file` if given, calling `callback(frame)` every `every` steps."""
    def frames(self, every: int, until: Optional[int] = None) -> Iterator[Simulation]:
        """Runs on `every` steps at a time, yielding the simulation at each stop."""
