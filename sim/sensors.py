"""Simulated 3-D sensors: an electromagnetic (EM) tracker and an FBG-like shape sensor.

Both report 3-D positions in their **own frame**, mm: ``p_s = R p_w + t`` with a rigid
transform of the world frame drawn from the seed (:func:`random_frame`), unknown to the
controller, as the camera's pose is. Neither needs OpenGL.

* :class:`EMTracker`: coils at chosen marker bands (NDI Aurora-like, 5-DoF sensors in a
  catheter): each reading is the true position plus isotropic Gaussian jitter.
* :class:`FBGShapeSensor`: a multi-core fibre along the backbone, read at ``K`` equally
  spaced arc-length stations from base to tip. Shape sensing integrates measured strain
  twice, so its error grows along the fibre; modelled as Gaussian noise of
  ``σ(s) = σ_tip (s / L)^1.5`` per axis. The fibre's base is taken as registered in a fixed
  frame (a fibre in a rolling shaft would report in the rolling frame instead).

Noise sizes are assumptions of this simulation (orders of magnitude of the Aurora's quoted
jitter and of published FBG tip errors over tens of mm), not calibrated device models.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np

if TYPE_CHECKING:
    from sim.world import SimWorld

MM_PER_M = 1000.0
"""Sensor readings are in mm."""


class RigidFrame(NamedTuple):
    """A sensor frame: ``p_sensor = R @ p_world + t``."""

    R: np.ndarray
    """Rotation ``(3, 3)`` (orthonormal, det +1)."""
    t_mm: np.ndarray
    """Translation ``(3,)``, mm."""

    def apply(self, p_world_m: np.ndarray) -> np.ndarray:
        """World points ``(M, 3)`` m -> sensor frame ``(M, 3)`` mm."""
        return (np.asarray(p_world_m, dtype=float) * MM_PER_M) @ self.R.T + self.t_mm


def random_frame(rng: np.random.Generator, max_offset_mm: float = 200.0) -> RigidFrame:
    """A uniformly random rotation (QR of a Gaussian matrix, sign-fixed) and an offset.

    Args:
        rng: random stream (seeded by the caller).
        max_offset_mm: each translation component is uniform in ``±max_offset_mm``.
    """
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))  # Haar-uniform
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return RigidFrame(q, rng.uniform(-max_offset_mm, max_offset_mm, 3))


@dataclasses.dataclass(frozen=True)
class EMConfig:
    """The simulated EM tracker."""

    points: tuple[str, ...] = ("m2", "tip")
    """Marker bands carrying a sensor coil (base to tip; the last one is the tip)."""
    sigma_mm: float = 0.05
    """Per-axis Gaussian jitter of a reading, mm (Aurora-class precision in a clean field,
    assumed; ``ddpmi bench beyond`` sweeps it)."""


@dataclasses.dataclass(frozen=True)
class FBGConfig:
    """The simulated FBG shape sensor."""

    stations: int = 8
    """K: read-out points at arc length s_k = k L / K, k = 1..K (the last is the tip)."""
    sigma_tip_mm: float = 0.1
    """Per-axis noise at the tip, mm; σ(s) = σ_tip (s/L)^1.5 along the fibre (assumed)."""


class EMTracker:
    """EM coils at marker bands; 3-D positions in the tracker's frame, mm."""

    kind = "em"
    point_dim = 3
    units = "mm"

    def __init__(
        self,
        world: SimWorld,
        frame: RigidFrame,
        rng: np.random.Generator,
        config: EMConfig | None = None,
    ) -> None:
        """Args:
        world: the simulated robot.
        frame: the tracker's frame (:func:`random_frame`).
        rng: noise stream.
        config: coil placement and noise.

        Raises:
            ValueError: a coil on a marker the robot does not have, or negative noise.
        """
        self.config = cfg = config or EMConfig()
        if not cfg.points or cfg.sigma_mm < 0:
            raise ValueError("EM tracker needs at least one coil and sigma_mm >= 0")
        names = [m.name for m in world.markers]
        missing = [p for p in cfg.points if p not in names]
        if missing:
            raise ValueError(f"{world.robot} has no marker {missing}; markers: {names}")
        self.world, self.frame, self.rng = world, frame, rng
        self._idx = [names.index(p) for p in cfg.points]
        self.names = tuple(f"em_{p}" for p in cfg.points)

    def true_positions(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """Noise-free coil positions ``(M, 3)`` mm (of ``data``, default the live state)."""
        return self.frame.apply(self.world.marker_positions(data)[self._idx])

    def read(self) -> np.ndarray:
        """One noisy reading of the live state ``(M, 3)`` mm."""
        with self.world.lock:
            p = self.true_positions()
        return p + self.rng.normal(0.0, self.config.sigma_mm, p.shape)


class FBGShapeSensor:
    """Backbone positions at K arc-length stations in the fibre's frame, mm."""

    kind = "fbg"
    point_dim = 3
    units = "mm"

    def __init__(
        self,
        world: SimWorld,
        frame: RigidFrame,
        rng: np.random.Generator,
        config: FBGConfig | None = None,
    ) -> None:
        """Args: as :class:`EMTracker`, with :class:`FBGConfig`.

        Raises:
            ValueError: fewer than one station or negative noise.
        """
        self.config = cfg = config or FBGConfig()
        if cfg.stations < 1 or cfg.sigma_tip_mm < 0:
            raise ValueError("FBG sensor needs stations >= 1 and sigma_tip_mm >= 0")
        self.world, self.frame, self.rng = world, frame, rng
        m = world.model
        links = sorted(
            (b for b in range(m.nbody) if m.body(b).name.startswith("link")),
            key=lambda b: int(m.body(b).name[4:]),
        )
        self._links = np.array(links)
        self._tip_site = m.site("tip").id
        self.fractions = np.arange(1, cfg.stations + 1) / cfg.stations
        self._sigma = cfg.sigma_tip_mm * self.fractions**1.5
        self.names = tuple(f"fbg_{k}" for k in range(1, cfg.stations + 1))

    def backbone(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """The backbone polyline (link origins, then the tip) ``(L+1, 3)`` m, world frame."""
        d = data or self.world.data
        return np.vstack([d.xpos[self._links], d.site_xpos[self._tip_site][None]])

    def true_positions(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """Noise-free station positions ``(K, 3)`` mm, interpolated by arc length."""
        line = self.backbone(data)
        seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        target = self.fractions * s[-1]
        pts = np.stack([np.interp(target, s, line[:, j]) for j in range(3)], axis=1)
        return self.frame.apply(pts)

    def read(self) -> np.ndarray:
        """One noisy reading ``(K, 3)`` mm."""
        with self.world.lock:
            p = self.true_positions()
        return p + self.rng.normal(size=p.shape) * self._sigma[:, None]


def make_sensor(
    world: SimWorld, kind: str, seed: int, config: EMConfig | FBGConfig | None = None
) -> EMTracker | FBGShapeSensor:
    """The ``"em"`` or ``"fbg"`` sensor of ``world``, its frame and noise drawn from ``seed``.

    ``config`` (an :class:`EMConfig` or :class:`FBGConfig`; None: the defaults) sets the
    sensor's points and noise.

    Raises:
        ValueError: for another kind.
    """
    frame_seq, noise_seq = np.random.SeedSequence([seed, 31]).spawn(2)
    frame = random_frame(np.random.default_rng(frame_seq))
    rng = np.random.default_rng(noise_seq)
    if kind == "em" and not isinstance(config, FBGConfig):
        return EMTracker(world, frame, rng, config)
    if kind == "fbg" and not isinstance(config, EMConfig):
        return FBGShapeSensor(world, frame, rng, config)
    raise ValueError(f"sensor kind must be 'em' or 'fbg' (with its own config), got {kind!r}")
