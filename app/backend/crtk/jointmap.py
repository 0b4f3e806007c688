"""Joint maps: which PSM joints are the controller's inputs, and each joint's safety numbers.

A joint map is a TOML file (built-ins in ``jointmaps/``; see docs/dvrk.md, "The joint map", for the schema)::

    description = "5 mm snake tool (400117 style) as the endowrist5 robot"

    [[joint]]                 # every joint of measured_js, in its order (dVRK >= 2.3 names)
    name = "wrist_pitch1"
    lower = -0.3927           # rad or m
    upper = 0.3927
    max_step = 0.02           # largest change of the setpoint per servo_jp command
    tolerance = 0.15          # the PID's tracking-error tolerance for this joint
    home = 0.0                # the simulator's home position

    [[input]]                 # the controller's inputs, in the controller's order
    name = "wrist_pitch"
    joints = ["wrist_pitch1", "wrist_pitch2"]   # paired joints are always sent equal
    scale = [1.0, 1.0]        # q_joint = scale * input   (default 1)

    [[coupling]]              # optional actuator fact on the inputs: sum(c_i u_i) <= bound
    coefficients = { tendon_a = -1.0, tendon_b = -1.0 }
    bound = -0.0003           # e.g. a cable pair never both slack

Mapping (``S`` the joints of input ``i``, ``s_j`` their scales):

.. math::  u_i = \\frac{1}{|S|} \\sum_{j \\in S} q_j / s_j, \\qquad q_j = s_j\\, u_i .

Joints that no input uses are held at their setpoint by the bridge.
"""

from __future__ import annotations

import dataclasses
import pathlib
import tomllib
from typing import Any, Literal

import numpy as np

from app.interfaces.arm import JointLimits

NameStyle = Literal["plain", "outer"]

#: Folder of the built-in maps (``load_joint_map("snake5mm")``).
BUILTIN_DIR = pathlib.Path(__file__).with_name("jointmaps")

#: Names that dVRK < 2.3 prefixed with ``outer_``; other names (``disc_1`` ...) are unchanged.
_OUTER_PREFIXED = frozenset(
    "yaw pitch insertion roll wrist_pitch wrist_yaw wrist_pitch1 wrist_yaw1 wrist_yaw2 "
    "wrist_pitch2 jaw".split()
)

#: ``max_step`` must stay this far below ``tolerance`` ("well below" the PID's fault).
MAX_STEP_FRACTION = 0.25


class JointMapError(ValueError):
    """A joint-map file is malformed; the message names the file, the key and what was expected."""


@dataclasses.dataclass(frozen=True)
class JointSpec:
    """One joint of the PSM's ``measured_js``."""

    name: str
    """dVRK >= 2.3 name (``wrist_pitch1``); the ``outer_`` form is derived."""
    lower: float
    """Lower position limit, rad or m."""
    upper: float
    """Upper position limit, rad or m."""
    max_step: float
    """Largest setpoint change per ``servo_jp`` command, rad or m."""
    tolerance: float
    """The PID's tracking-error tolerance (|setpoint - measured| that faults), rad or m."""
    home: float = 0.0
    """Home position (used by the simulated PSM), rad or m."""


@dataclasses.dataclass(frozen=True)
class InputSpec:
    """One controller input and the joints it drives."""

    name: str
    """Input name as the controller sees it (``Arm.joint_names``)."""
    joints: tuple[str, ...]
    """Joint names it drives; more than one for a snake tool's paired joints."""
    scale: tuple[float, ...]
    """``q_joint = scale * input`` per joint (non-zero)."""


def outer_name(name: str) -> str:
    """dVRK < 2.3 joint name for a dVRK >= 2.3 name."""
    return f"outer_{name}" if name in _OUTER_PREFIXED else name


@dataclasses.dataclass(frozen=True)
class JointMap:
    """A validated joint map (build with :func:`load_joint_map` or :func:`parse_joint_map`)."""

    description: str
    """What tool and robot this map is for."""
    joints: tuple[JointSpec, ...]
    """Every joint of ``measured_js``, in order."""
    inputs: tuple[InputSpec, ...]
    """The controller's inputs, in order."""
    couplings: tuple[tuple[tuple[float, ...], float], ...] = ()
    """Rows ``(coefficients per input, bound)`` of the inputs' coupling ``A u <= b``."""
    source: str = "<memory>"
    """File the map was read from."""

    def names(self, style: NameStyle = "plain") -> tuple[str, ...]:
        """Joint names as ``measured_js`` carries them in the given dVRK naming style."""
        plain = tuple(j.name for j in self.joints)
        return plain if style == "plain" else tuple(outer_name(n) for n in plain)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the controller's inputs."""
        return tuple(i.name for i in self.inputs)

    def _column(self, field: str) -> np.ndarray:
        return np.array([getattr(j, field) for j in self.joints], dtype=float)

    @property
    def lower(self) -> np.ndarray:
        """Joint lower limits, shape ``(N,)``."""
        return self._column("lower")

    @property
    def upper(self) -> np.ndarray:
        """Joint upper limits, shape ``(N,)``."""
        return self._column("upper")

    @property
    def max_step(self) -> np.ndarray:
        """Per-command step caps, shape ``(N,)``."""
        return self._column("max_step")

    @property
    def tolerance(self) -> np.ndarray:
        """PID tracking tolerances, shape ``(N,)``."""
        return self._column("tolerance")

    @property
    def home(self) -> np.ndarray:
        """Home positions, shape ``(N,)``."""
        return self._column("home")

    @property
    def matrix(self) -> np.ndarray:
        """``A`` with ``q_inputs_joints = A u``: shape ``(N, n)``, scale at (joint, input)."""
        index = {j.name: k for k, j in enumerate(self.joints)}
        a = np.zeros((len(self.joints), len(self.inputs)))
        for i, spec in enumerate(self.inputs):
            for name, s in zip(spec.joints, spec.scale, strict=True):
                a[index[name], i] = s
        return a

    @property
    def driven(self) -> np.ndarray:
        """``(N,) bool``: joints that some input drives (the others are held)."""
        return np.any(self.matrix != 0.0, axis=1)

    def to_inputs(self, q: np.ndarray) -> np.ndarray:
        """Joint positions ``(N,)`` -> inputs ``(n,)``: the mean of ``q_j / s_j`` over each input's joints."""
        a = self.matrix
        counts = np.count_nonzero(a, axis=0)
        safe = np.where(a != 0.0, a, 1.0)
        return np.sum(np.where(a != 0.0, q[:, None] / safe, 0.0), axis=0) / counts

    def to_joints(self, u: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Inputs ``(n,)`` -> joints ``(N,)``: driven joints ``s_j u_i``, others from ``reference``."""
        return np.where(self.driven, self.matrix @ u, reference)

    def _per_input(self, values: np.ndarray, reduce: Any) -> np.ndarray:
        a = self.matrix
        out = []
        for i in range(len(self.inputs)):
            rows = np.nonzero(a[:, i])[0]
            out.append(reduce(values[rows] / np.abs(a[rows, i])))
        return np.array(out)

    @property
    def input_limits(self) -> JointLimits:
        """Input limits: the intersection over each input's joints of ``[lower, upper] / s_j``."""
        a = self.matrix
        lo, hi = [], []
        for i in range(len(self.inputs)):
            rows = np.nonzero(a[:, i])[0]
            ends = np.stack([self.lower[rows] / a[rows, i], self.upper[rows] / a[rows, i]])
            lo.append(float(np.max(np.min(ends, axis=0))))
            hi.append(float(np.min(np.max(ends, axis=0))))
        if not self.couplings:
            return JointLimits(lower=np.array(lo), upper=np.array(hi))
        A = np.array([row for row, _ in self.couplings])
        b = np.array([bound for _, bound in self.couplings])
        return JointLimits(lower=np.array(lo), upper=np.array(hi), A=A, b=b)

    @property
    def input_max_step(self) -> np.ndarray:
        """Per-command step cap of each input, ``min_j max_step_j / |s_j|``, shape ``(n,)``."""
        return self._per_input(self.max_step, np.min)


def _need(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in table:
        raise JointMapError(f"{where}: missing key '{key}'")
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise JointMapError(f"{where}: '{key}' must be {names}, got {value!r}")
    return value


def _joint(table: dict[str, Any], where: str) -> JointSpec:
    num = (int, float)
    spec = JointSpec(
        name=_need(table, "name", str, where),
        lower=float(_need(table, "lower", num, where)),
        upper=float(_need(table, "upper", num, where)),
        max_step=float(_need(table, "max_step", num, where)),
        tolerance=float(_need(table, "tolerance", num, where)),
        home=float(table.get("home", 0.0)),
    )
    where = f"{where} ({spec.name})"
    if not spec.lower < spec.upper:
        raise JointMapError(
            f"{where}: 'lower' must be below 'upper' ({spec.lower} >= {spec.upper})"
        )
    if not spec.tolerance > 0:
        raise JointMapError(f"{where}: 'tolerance' must be > 0, got {spec.tolerance}")
    if not 0 < spec.max_step <= MAX_STEP_FRACTION * spec.tolerance:
        raise JointMapError(
            f"{where}: 'max_step' must be in (0, {MAX_STEP_FRACTION:g} x tolerance = "
            f"{MAX_STEP_FRACTION * spec.tolerance:g}], got {spec.max_step}"
        )
    if not spec.lower <= spec.home <= spec.upper:
        raise JointMapError(f"{where}: 'home' {spec.home} is outside [lower, upper]")
    return spec


def _input(table: dict[str, Any], where: str, known: set[str]) -> InputSpec:
    name = _need(table, "name", str, where)
    joints = _need(table, "joints", list, where)
    if not joints or not all(isinstance(j, str) for j in joints):
        raise JointMapError(f"{where} ({name}): 'joints' must be a non-empty list of joint names")
    unknown = [j for j in joints if j not in known]
    if unknown:
        raise JointMapError(
            f"{where} ({name}): unknown joint(s) {unknown}; joints: {sorted(known)}"
        )
    scale = table.get("scale", [1.0] * len(joints))
    if (
        not isinstance(scale, list)
        or len(scale) != len(joints)
        or not all(isinstance(s, int | float) and not isinstance(s, bool) and s != 0 for s in scale)
    ):
        raise JointMapError(
            f"{where} ({name}): 'scale' must be {len(joints)} non-zero numbers, got {scale!r}"
        )
    return InputSpec(name=name, joints=tuple(joints), scale=tuple(float(s) for s in scale))


def _coupling(
    table: dict[str, Any], where: str, inputs: list[str]
) -> tuple[tuple[float, ...], float]:
    coeffs = _need(table, "coefficients", dict, where)
    unknown = [k for k in coeffs if k not in inputs]
    if unknown or not coeffs:
        raise JointMapError(f"{where}: 'coefficients' must name inputs of {inputs}, got {coeffs}")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in coeffs.values()):
        raise JointMapError(f"{where}: 'coefficients' must be numbers, got {coeffs}")
    if not any(v != 0 for v in coeffs.values()):
        raise JointMapError(f"{where}: 'coefficients' are all zero")
    bound = float(_need(table, "bound", (int, float), where))
    return tuple(float(coeffs.get(name, 0.0)) for name in inputs), bound


def parse_joint_map(data: dict[str, Any], source: str = "<memory>") -> JointMap:
    """Validate a parsed TOML document into a :class:`JointMap`.

    Raises:
        JointMapError: naming ``source``, the key and what was expected.
    """
    joints_raw = data.get("joint")
    if not isinstance(joints_raw, list) or not joints_raw:
        raise JointMapError(f"{source}: expected one or more [[joint]] tables")
    joints = tuple(_joint(t, f"{source}: [[joint]] #{k + 1}") for k, t in enumerate(joints_raw))
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise JointMapError(f"{source}: duplicate joint names in {names}")
    inputs_raw = data.get("input")
    if not isinstance(inputs_raw, list) or not inputs_raw:
        raise JointMapError(f"{source}: expected one or more [[input]] tables")
    inputs = tuple(
        _input(t, f"{source}: [[input]] #{k + 1}", set(names)) for k, t in enumerate(inputs_raw)
    )
    used = [j for i in inputs for j in i.joints]
    if len(set(used)) != len(used):
        raise JointMapError(f"{source}: a joint is driven by two inputs ({used})")
    if len({i.name for i in inputs}) != len(inputs):
        raise JointMapError(f"{source}: duplicate input names")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise JointMapError(f"{source}: 'description' must be a string")
    couplings_raw = data.get("coupling", [])
    if not isinstance(couplings_raw, list):
        raise JointMapError(f"{source}: 'coupling' must be [[coupling]] tables")
    couplings = tuple(
        _coupling(t, f"{source}: [[coupling]] #{k + 1}", [i.name for i in inputs])
        for k, t in enumerate(couplings_raw)
    )
    jm = JointMap(
        description=description, joints=joints, inputs=inputs, couplings=couplings, source=source
    )
    limits = jm.input_limits
    for spec, lo, hi in zip(inputs, limits.lower, limits.upper, strict=True):
        if not lo < hi:
            raise JointMapError(f"{source}: input '{spec.name}' has an empty range after scaling")
    return jm


def builtin_joint_maps() -> tuple[str, ...]:
    """Names of the built-in maps."""
    return tuple(sorted(p.stem for p in BUILTIN_DIR.glob("*.toml")))


def load_joint_map(name_or_path: str | pathlib.Path) -> JointMap:
    """Load a built-in map by name (``"snake5mm"``) or any map file by path.

    Raises:
        JointMapError: unknown name, unreadable file, bad TOML or invalid content.
    """
    path = pathlib.Path(name_or_path)
    if not path.suffix and not path.exists():
        path = BUILTIN_DIR / f"{name_or_path}.toml"
        if not path.exists():
            raise JointMapError(
                f"unknown joint map {str(name_or_path)!r}: give a .toml path or one of "
                f"{', '.join(builtin_joint_maps())}"
            )
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise JointMapError(f"{path}: cannot read the joint map: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise JointMapError(f"{path}: not valid TOML: {exc}") from exc
    return parse_joint_map(data, str(path))
