"""``SimWorld``: one scene with one robot, its arm, its camera and the simulator's ground truth.

Lockstep (default): time passes only when someone calls ``world.arm.advance(dt)`` (or waits on
a move); runs are deterministic for a seed and as fast as the CPU allows. Real time
(``realtime=True``): a physics thread steps the simulation at wall-clock pace; the arm and the
camera access the shared ``MjData`` under :attr:`SimWorld.lock`.

Random streams, all from ``seed``: the camera perturbation and the frame drops each draw from
their own child of ``np.random.SeedSequence(seed)``, so neither depends on the other.
"""

from __future__ import annotations

import pathlib
import threading
import time

import mujoco
import numpy as np

from sim import oracle, sensing, targets
from sim.actuation import ActuationConfig, Drive, friction_for_width, input_spec, resolve_actuation
from sim.appearance import Appearance, check_appearance
from sim.arm import SimArm, SimArmConfig
from sim.build import build_model, perturb_camera
from sim.camera import SimCamera
from sim.markers import MarkerSpec
from sim.projection import BandCentroids, PinholeCamera, pinhole
from sim.robots import get_design
from sim.scene import Scene
from sim.scene_parse import load_scene
from sim.surface_points import PinnedPoints, pin, project, visible

HOME_SETTLE_S = 0.8
"""Physics time spent settling into the home pose when the world is built, s."""


class SimWorld:
    """A simulated robot in a scene (see the module docstring)."""

    def __init__(
        self,
        scene: Scene | str | pathlib.Path,
        robot: str | None = None,
        *,
        seed: int = 0,
        render: bool = True,
        realtime: bool = False,
        control_period_s: float = 1 / 15,
        resolution: tuple[int, int] | None = None,
        actuation: ActuationConfig | None = None,
        arm_config: SimArmConfig | None = None,
        appearance: Appearance = "markers",
    ):
        """Args:
        scene: A loaded scene, a built-in name (``"free"``, ``"deformable_object:clamped"``) or a path.
        robot: ``"endowrist5"`` or ``"cm3"``; None = the scene's default robot.
        seed: Seeds the camera perturbation and the frame drops.
        render: Render camera frames. False (headless): :attr:`camera` still reports its
            resolution but ``read()`` returns None and no OpenGL context is ever created.
        realtime: Run physics in a thread at wall-clock pace instead of lockstep.
        control_period_s: Period of :meth:`step` and of the target sampler's moves, s.
        resolution: ``(width, height)`` px of camera and ground truth; None = the scene's.
        actuation: Drive non-idealities; None = robot default with the scene's overrides.
        arm_config: Arm behaviour (name, move speed, jump tolerance).
        appearance: ``markers`` (colour bands) or ``metal`` (bare textured instrument for
            Lucas-Kanade; same physics and ground truth), see :mod:`sim.appearance`.
        """
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.config = self.scene.config(robot)
        self.robot = self.config.robot
        self.design = get_design(self.robot)
        if control_period_s <= 0:
            raise ValueError(f"control_period_s must be > 0, got {control_period_s}")
        self.control_period_s = float(control_period_s)
        self.resolution = tuple(resolution or self.config.camera.resolution)
        built = build_model(self.config, self.resolution, check_appearance(appearance))  # type: ignore[arg-type]
        self.appearance = appearance
        self.built = built
        self.model, self.data = built.model, mujoco.MjData(built.model)
        self.lock = threading.RLock()
        self.realtime = bool(realtime)
        self.actuation = actuation or resolve_actuation(self.robot, self.config.actuation)
        self._apply_actuation()
        self.inputs = input_spec(self.robot, self.config.home, self.actuation)
        mujoco.mj_forward(self.model, self.data)
        rest = self.data.ten_length[: self.design.n_tendons].copy()
        self.drive = Drive(self.design, self.actuation, rest)
        self.markers: tuple[MarkerSpec, ...] = self.design.markers
        self._marker_sites = np.array([self.model.site(m.site).id for m in self.markers])
        self._band_geoms = np.array([self.model.geom(f"band_{m.name}").id for m in self.markers])
        band = self.model.geom_size[self._band_geoms[0]]
        self._bands = BandCentroids(float(band[0]), float(band[1]), self.design.radius_m)
        self._cam_nominal = (
            self.model.cam_pos[built.camera_id].copy(),
            self.model.cam_quat[built.camera_id].copy(),
            float(self.model.cam_fovy[built.camera_id]),
        )
        self._surface: PinnedPoints | None = None  # track_surface: the points' definition
        self._robot_root = self.model.body("shaft").id  # surface pins must land on the robot
        self._settle_home()
        self.arm = SimArm(self, self.inputs, self.drive.rates, arm_config)
        self.camera = SimCamera(
            self.model,
            self.data,
            self.lock,
            built.camera_id,
            self.resolution,
            self.config.noise,
            lambda: self._drop_rng,
            enabled=render,
        )
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._closed = False
        self.reset(seed)
        if self.realtime:
            self._thread = threading.Thread(
                target=self._physics_loop, name="sim-physics", daemon=True
            )
            self._thread.start()

    # --- construction ------------------------------------------------------------------
    def _apply_actuation(self) -> None:
        n = self.design.n_tendons
        friction = friction_for_width(self.design, self.actuation.hysteresis_m)
        self.model.tendon_frictionloss[:n] = friction
        # MuJoCo's noslip pass cancels tendon dry friction (measured: no loop at all), so it
        # runs only on robots without hysteresis; elliptic cones keep plates chatter-free.
        self.model.opt.noslip_iterations = 0 if friction > 0 else 2

    def _settle_home(self) -> None:
        """Drive from straight to the home pose, settle, and keep that state for resets."""
        self.drive.motor[:] = 0.0
        self.data.ctrl[:] = self.drive.ctrl()
        self._setpoint_fn = lambda _t: self.inputs.home
        self._step(int(round(HOME_SETTLE_S / self.model.opt.timestep)))
        self.data.time = 0.0
        self._home_motor = self.drive.motor.copy()
        size = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION)
        self._home_state = np.empty(size)
        mujoco.mj_getState(
            self.model, self.data, self._home_state, mujoco.mjtState.mjSTATE_INTEGRATION
        )

    # --- physics -----------------------------------------------------------------------
    def _step(self, n: int) -> None:
        """``n`` physics steps: motors slew towards the arm's target, then ``mj_step``."""
        m, d, drive = self.model, self.data, self.drive
        dt = m.opt.timestep
        target = self._setpoint_fn
        last = None
        for _ in range(n):
            goal = target(d.time)
            if last is None or not np.array_equal(drive.motor, goal):
                drive.slew(goal, dt)
                d.ctrl[:] = drive.ctrl()
                last = goal
            mujoco.mj_step(m, d)

    def run(self, duration_s: float) -> None:
        """Plant protocol: lockstep steps ``duration_s`` now; real time waits for it to pass."""
        if not self.realtime:
            with self.lock:
                self._carry += duration_s / self.model.opt.timestep
                n = int(self._carry + 1e-9)
                self._carry -= n
                self._step(n)
            return
        t_end = self.time_s + duration_s
        while self.time_s < t_end and self._thread is not None and self._thread.is_alive():
            time.sleep(0.001)

    def _physics_loop(self) -> None:
        dt = self.model.opt.timestep
        wall0, sim0 = time.monotonic(), self.time_s
        while not self._stop.is_set():
            behind = (time.monotonic() - wall0) - (self.time_s - sim0)
            if behind > 0.25:  # cannot keep up: drop the backlog instead of spiralling
                wall0, sim0 = time.monotonic(), self.time_s
                behind = 0.0
            n = min(int(behind / dt), 10)
            if n > 0:
                with self.lock:
                    self._step(n)
            else:
                time.sleep(dt)

    @property
    def time_s(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    sim_time_s = time_s

    def motor_position(self) -> np.ndarray:
        """Plant protocol: motor positions ``(n,)``."""
        return self.drive.motor

    def step(self) -> None:
        """Advance one control period (lockstep convenience)."""
        self.arm.advance(self.control_period_s)

    # --- ground truth ------------------------------------------------------------------
    @property
    def home_position(self) -> np.ndarray:
        """The start pose ``(n,)`` (bent and rolled: roll is unobservable from straight)."""
        return self.inputs.home.copy()

    def feature_indices(self, role: str) -> tuple[int, ...]:
        """Indices into :attr:`markers` for ``"tip"`` (1), ``"curvature"`` (3) or ``"s_shape"`` (5)."""
        return sensing.feature_indices(self.markers, self.config.features, role, self.robot)

    def pinhole(self) -> PinholeCamera:
        """The true (perturbed) camera at the current resolution (oracle only)."""
        with self.lock:
            return self._pinhole_in(self.data)

    def marker_positions(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """``(M, 3)`` world positions of the marker points, m."""
        return (data or self.data).site_xpos[self._marker_sites].copy()

    def _pinhole_in(self, data: mujoco.MjData) -> PinholeCamera:
        """The true camera in physics state ``data``."""
        return pinhole(self.model, data, self.built.camera_id, *self.resolution)

    def points_in(self, data: mujoco.MjData) -> np.ndarray:
        """``(M, 2)`` true marker pixels for physics state ``data`` (see :meth:`true_points`)."""
        cam = self._pinhole_in(data)
        surface = None if self._surface is None else project(data, cam, self._surface)
        pinned = None if self._surface is None else (self._surface.body >= 0)[:, None]
        if pinned is not None and pinned.all():  # no band stands in: none to compute
            return surface
        frames = data.geom_xmat[self._band_geoms].reshape(-1, 3, 3)
        bands = self._bands(cam, data.geom_xpos[self._band_geoms], frames)
        return bands if pinned is None else np.where(pinned, surface, bands)

    def track_surface(self, pixels: np.ndarray | None) -> None:
        """From now on the true points are the robot surface seen at ``pixels`` ``(M, 2)`` px
        now, pinned to its bodies: what a point tracker (Lucas-Kanade) given these pixels
        follows, instead of the band centroids a colour tracker measures (on the EndoWrist
        the two part by up to ~13 px once it rolls). :meth:`true_points`, the noisy points,
        the target sampler and the oracle then share that definition; a pixel that shows no
        robot surface keeps its band centroid. None: back to the band centroids.
        """
        with self.lock:
            self._surface = None
            if pixels is not None:
                pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
                if len(pixels) != len(self.markers):
                    raise ValueError(
                        f"track_surface needs {len(self.markers)} pixels (one per marker), "
                        f"got {len(pixels)}"
                    )
                self._surface = self.pin_points(pixels)

    @property
    def tracks_surface(self) -> bool:
        """True after :meth:`track_surface` with pixels: the true points are surface points."""
        return self._surface is not None

    def surface_visible_in(self, data: mujoco.MjData) -> np.ndarray:
        """``(M,) bool`` for state ``data``: the camera sees each true point (a surface point
        of :meth:`track_surface` is hidden once the body turns it away; band centroids are
        always seen)."""
        if self._surface is None:
            return np.ones(len(self.markers), dtype=bool)
        return self.surface_visible(self._surface, data) | (self._surface.body < 0)

    def true_points(self) -> np.ndarray:
        """``(M, 2)`` px: where each marker band appears, exactly (test and benchmark oracle only).

        The centroid of the band's visible surface (:class:`sim.projection.BandCentroids`),
        i.e. what an ideal colour tracker measures; it differs from the projection of the
        band's axis point (:meth:`axis_points`) by the visible-surface bias (up to a few px
        on the EndoWrist). The same points feed :meth:`noisy_points`, the target sampler and
        the oracle, so headless and rendered runs share one feature definition. After
        :meth:`track_surface`, the pinned surface points instead.
        """
        with self.lock:
            return self.points_in(self.data)

    def axis_points(self) -> np.ndarray:
        """``(M, 2)`` px: projection of each band's centre point on the robot axis."""
        with self.lock:
            return self.pinhole().project(self.marker_positions())

    def pin_points(self, pixels: np.ndarray, data: mujoco.MjData | None = None) -> PinnedPoints:
        """Pin the robot surface seen at ``pixels`` ``(M, 2)`` px to its bodies: the points a
        point tracker given these pixels follows (:mod:`sim.surface_points`). ``data``: a
        copied state (e.g. of a delayed frame); None: now."""
        with self.lock:
            state = self.data if data is None else data
            return pin(self.model, state, self._pinhole_in(state), pixels, self._robot_root)

    def surface_points(self, pinned: PinnedPoints, data: mujoco.MjData | None = None) -> np.ndarray:
        """``(M, 2)`` px of surface points pinned by :meth:`pin_points` in state ``data``
        (None: now); test and benchmark oracle only."""
        with self.lock:
            state = self.data if data is None else data
            return project(state, self._pinhole_in(state), pinned)

    def surface_visible(
        self, pinned: PinnedPoints, data: mujoco.MjData | None = None
    ) -> np.ndarray:
        """``(M,) bool``: the camera sees each pinned surface point in state ``data`` (None:
        now)."""
        with self.lock:
            state = self.data if data is None else data
            return visible(self.model, state, self._pinhole_in(state), pinned)

    def noisy_points(self, rng: np.random.Generator) -> np.ndarray:
        """True points plus Gaussian pixel noise of the scene's sigma, ``(M, 2)`` px."""
        p = self.true_points()
        sigma = self.config.noise.pixel_sigma_px * self.resolution[0] / 320
        return p + rng.normal(0.0, sigma, p.shape) if sigma > 0 else p

    def contact(self) -> bool:
        """True when the robot touches an obstacle at the current step."""
        with self.lock:
            return sensing.robot_contact(self.model, self.data, self.built)

    def contact_info(self) -> dict[str, sensing.ContactInfo]:
        """Obstacle name -> normal force (N) and deepest penetration (m) with the robot."""
        with self.lock:
            return sensing.contact_info(self.model, self.data, self.built)

    def geometry(self) -> list[sensing.GeomInfo]:
        """Geoms of robot and obstacles at the current pose, for a 3-D viewer."""
        with self.lock:
            return sensing.geometry(self.model, self.data, self.built)

    def sample_target(self, rng: np.random.Generator) -> tuple[float, float]:
        """A tip target ``(u, v)`` px the robot can reach here (see :func:`sim.targets.sample_target`)."""
        return targets.sample_target(self, rng)

    def sample_radius(self, rng: np.random.Generator) -> float:
        """A reachable radius of curvature of the curvature points, px."""
        return targets.sample_radius(self, rng)

    def oracle_jacobian(self, feature_fn, **kwargs) -> np.ndarray:
        """True ``dΓ/dθ`` ``(N, n)`` by finite differences of settled poses (:func:`sim.oracle.jacobian`)."""
        return oracle.jacobian(self, feature_fn, **kwargs)

    def copy_state(self) -> tuple[mujoco.MjData, np.ndarray]:
        """A private copy of the physics data and the motor positions (for samplers and the oracle)."""
        with self.lock:
            d = mujoco.MjData(self.model)
            mujoco.mj_copyData(d, self.model, self.data)
            return d, self.drive.motor.copy()

    # --- lifecycle ---------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Back to the settled home pose, arm DISABLED; a new ``seed`` redraws camera and drops."""
        with self.lock:
            if seed is not None:
                self.seed = int(seed)
            cam_seq, drop_seq = np.random.SeedSequence(self.seed).spawn(2)
            self._drop_rng = np.random.default_rng(drop_seq)
            perturb_camera(
                self.model,
                self.built.camera_id,
                self._cam_nominal,
                self.config.camera,
                np.random.default_rng(cam_seq),
            )
            mujoco.mj_setState(
                self.model, self.data, self._home_state, mujoco.mjtState.mjSTATE_INTEGRATION
            )
            self.drive.motor[:] = self._home_motor
            mujoco.mj_forward(self.model, self.data)
            self._carry = 0.0
            self.arm.reset()
            self._setpoint_fn = self.arm.target
            self.camera.reset()

    def close(self) -> None:
        """Stop the physics thread, free the renderer; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.arm.close()
        self.camera.close()

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
