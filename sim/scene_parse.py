"""Read and validate scene files (schema: ``sim/scenes/README.md``)."""

from __future__ import annotations

import math
import pathlib
import tomllib

from sim._reader import Reader, SceneError, apply_override
from sim.robots import ROBOTS, get_design
from sim.scene import (
    SCENES_DIR,
    ActuationSpec,
    CameraSpec,
    EnvironmentSpec,
    FeatureSpec,
    NoiseSpec,
    ObstacleSpec,
    RadiusSpec,
    Scene,
    SceneConfig,
    StiffnessSpec,
    TargetSpec,
)

SHAPE_SIZES = {
    "box": 3,
    "sphere": 1,
    "cylinder": 2,
    "capsule": 2,
    "ellipsoid": 3,
    "mesh": 3,
    "rod": 2,
}
"""Number of ``size`` entries per shape."""

TOP_KEYS = (
    "name",
    "description",
    "robot",
    "default_variant",
    "variants",
    "per_robot",
    "camera",
    "obstacles",
    "features",
    "noise",
    "target",
    "radius",
    "home",
    "actuation",
    "environment",
)
RESOLVED_KEYS = TOP_KEYS[5:]


def list_scenes() -> list[str]:
    """Names of the built-in scenes (sorted)."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.toml"))


def _camera(r: Reader) -> CameraSpec:
    r.check_keys(
        (
            "pos",
            "lookat",
            "up",
            "distance_m",
            "azimuth_deg",
            "elevation_deg",
            "fovy_deg",
            "resolution",
            "perturbation",
        )
    )
    lookat = r.vector("lookat", 3, unit="m")
    if r.has("pos"):
        pos = r.vector("pos", 3, unit="m")
    else:
        dist = r.number("distance_m", None, 1e-3, 10.0, "m")
        az = math.radians(r.number("azimuth_deg", 0.0, -180, 180, "deg"))
        el = math.radians(r.number("elevation_deg", 0.0, -89, 89, "deg"))
        offset = (math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el))
        pos = tuple(a + dist * b for a, b in zip(lookat, offset, strict=True))
    if math.dist(pos, lookat) < 1e-3:
        raise r.error("pos", "a camera position at least 1 mm from 'lookat'", pos)
    w, h = r.vector("resolution", 2, (320, 240), 16, 4096, "px")
    p = r.table("perturbation")
    p.check_keys(("pos_sigma_m", "rot_sigma_deg", "fovy_sigma_deg"))
    return CameraSpec(
        pos=pos,  # type: ignore[arg-type]
        lookat=lookat,  # type: ignore[arg-type]
        up=r.vector("up", 3, (0, 0, 1)),  # type: ignore[arg-type]
        fovy_deg=r.number("fovy_deg", 45.0, 5.0, 150.0, "deg"),
        resolution=(int(w), int(h)),
        pos_sigma_m=p.number("pos_sigma_m", 0.0, 0.0, 0.05, "m"),
        rot_sigma_deg=p.number("rot_sigma_deg", 0.0, 0.0, 20.0, "deg"),
        fovy_sigma_deg=p.number("fovy_sigma_deg", 0.0, 0.0, 20.0, "deg"),
    )


def _stiffness(r: Reader, shape: str) -> StiffnessSpec:
    r.check_keys(
        (
            "kind",
            "stiffness_n_per_m",
            "damping_ns_per_m",
            "depth_m",
            "stiff_stiffness_n_per_m",
            "axes",
            "rotational_n_m_per_rad",
            "mass_kg",
            "travel_m",
        )
    )
    kind = r.string("kind", "rigid", ("rigid", "deformable", "variable"))
    needs_k = kind != "rigid"
    axes = r.string("axes", "z")
    if not axes or any(a not in "xyz" for a in axes) or len(set(axes)) != len(axes):
        raise r.error("axes", "a non-empty subset of 'xyz' such as 'z' or 'xyz'", axes)
    if shape == "rod" and kind != "deformable":
        raise r.error("kind", "'deformable' for a rod (its bending stiffness)", kind)
    spec = StiffnessSpec(
        kind=kind,
        stiffness_n_per_m=r.number("stiffness_n_per_m", None if needs_k else 0.0, 0.0, 1e6, "N/m"),
        damping_ns_per_m=r.number("damping_ns_per_m", 0.0, 0.0, 1e4, "N s/m"),
        depth_m=r.number("depth_m", None if kind == "variable" else 0.0, 0.0, 0.1, "m"),
        stiff_stiffness_n_per_m=r.number(
            "stiff_stiffness_n_per_m", None if kind == "variable" else 0.0, 0.0, 1e6, "N/m"
        ),
        axes=axes,
        rotational_n_m_per_rad=r.number("rotational_n_m_per_rad", 0.0, 0.0, 100.0, "N m/rad"),
        mass_kg=r.number("mass_kg", 0.05, 1e-4, 10.0, "kg"),
        travel_m=r.number("travel_m", 0.02, 1e-4, 0.2, "m"),
    )
    if needs_k and spec.stiffness_n_per_m <= 0:
        raise r.error("stiffness_n_per_m", f"a positive number for a {kind} obstacle (N/m)", 0)
    return spec


def _obstacle(r: Reader, base_dir: pathlib.Path) -> ObstacleSpec:
    r.check_keys(
        (
            "name",
            "shape",
            "size",
            "pos",
            "euler_deg",
            "rgba",
            "friction",
            "stiffness",
            "mesh",
            "segments",
            "boundary",
        )
    )
    name = r.string("name")
    if not name.isidentifier():
        raise r.error("name", "an identifier (letters, digits, underscores)", name)
    shape = r.string("shape", None, SHAPE_SIZES)
    size = r.vector(
        "size", SHAPE_SIZES[shape], (1, 1, 1) if shape == "mesh" else None, 1e-5, 2.0, "m"
    )
    mesh_file = None
    if shape == "mesh":
        mesh_path = pathlib.Path(r.string("mesh"))
        mesh_path = mesh_path if mesh_path.is_absolute() else base_dir / mesh_path
        if mesh_path.suffix.lower() not in (".stl", ".obj", ".msh") or not mesh_path.is_file():
            raise r.error(
                "mesh",
                "an existing .stl, .obj or .msh file (relative to the scene)",
                str(mesh_path),
            )
        mesh_file = str(mesh_path)
    return ObstacleSpec(
        name=name,
        shape=shape,
        size=size,
        pos=r.vector("pos", 3, unit="m"),  # type: ignore[arg-type]
        euler_deg=r.vector("euler_deg", 3, (0, 0, 0), unit="deg"),  # type: ignore[arg-type]
        rgba=r.vector("rgba", 4, (0.7, 0.7, 0.7, 1), 0, 1),  # type: ignore[arg-type]
        friction=r.number("friction", 0.5, 0.0, 5.0),
        stiffness=_stiffness(r.table("stiffness"), shape),
        mesh_file=mesh_file,
        segments=r.integer("segments", 8, 2, 40),
        boundary=r.string("boundary", "cantilever", ("cantilever", "clamped")),
    )


def _features(r: Reader, robot: str) -> FeatureSpec:
    r.check_keys(("tip", "curvature", "s_shape"))
    design = get_design(robot)
    names = [m.name for m in design.markers]
    spec = FeatureSpec(
        tip=r.string("tip", design.markers[-1].name),
        curvature=r.strings("curvature", design.curvature),  # type: ignore[arg-type]
        s_shape=r.strings("s_shape", design.s_shape),
    )
    for key, value in (
        ("tip", (spec.tip,)),
        ("curvature", spec.curvature),
        ("s_shape", spec.s_shape),
    ):
        bad = [v for v in value if v not in names]
        if bad:
            raise r.error(key, f"marker names of {robot} from {names}", bad)
    if len(spec.curvature) != 3:
        raise r.error("curvature", "exactly 3 marker names", list(spec.curvature))
    if spec.s_shape and len(spec.s_shape) != 5:
        raise r.error("s_shape", "exactly 5 marker names (or none)", list(spec.s_shape))
    return spec


def _config(r: Reader, robot: str, base_dir: pathlib.Path) -> SceneConfig:
    n, t, rad, act, env = (
        r.table(k) for k in ("noise", "target", "radius", "actuation", "environment")
    )
    n.check_keys(("pixel_sigma_px", "frame_drop_rate", "latency_frames"))
    t.check_keys(("mode", "uv", "contact", "margin_px", "min_move_px", "tries"))
    rad.check_keys(("min_px", "max_px"))
    act.check_keys(("slack_m", "hysteresis_m", "pretension_m"))
    env.check_keys(("floor_z_m", "floor_rgba"))
    obstacles = tuple(_obstacle(o, base_dir) for o in r.tables("obstacles"))
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        raise r.error("obstacles", "unique obstacle names", names)
    mode = t.string("mode", "sample", ("sample", "fixed"))
    contact_default = "required" if obstacles else "any"
    radius = RadiusSpec(
        rad.number("min_px", 120.0, 1.0, 1e5, "px"), rad.number("max_px", 600.0, 1.0, 1e5, "px")
    )
    if radius.min_px >= radius.max_px:
        raise rad.error(
            "max_px", f"a number greater than min_px ({radius.min_px:g})", radius.max_px
        )
    home = r.vector("home", 3) if r.has("home") else None
    return SceneConfig(
        robot=robot,
        camera=_camera(r.table("camera", required=True)),
        obstacles=obstacles,
        features=_features(r.table("features"), robot),
        noise=NoiseSpec(
            pixel_sigma_px=n.number("pixel_sigma_px", 0.0, 0.0, 50.0, "px"),
            frame_drop_rate=n.number("frame_drop_rate", 0.0, 0.0, 0.95),
            latency_frames=n.integer("latency_frames", 0, 0, 30),
        ),
        target=TargetSpec(
            mode=mode,
            uv=t.vector("uv", 2, unit="px") if mode == "fixed" else None,  # type: ignore[arg-type]
            contact=t.string("contact", contact_default, ("required", "avoid", "any")),
            margin_px=t.number("margin_px", 25.0, 0.0, 1000.0, "px"),
            min_move_px=t.number("min_move_px", 20.0, 0.0, 1000.0, "px"),
            tries=t.integer("tries", 300, 1, 10000),
        ),
        radius=radius,
        home=home,
        actuation=ActuationSpec(
            slack_m=act.number("slack_m", 0.0, 0.0, 0.002, "m") if act.has("slack_m") else None,
            hysteresis_m=act.number("hysteresis_m", 0.0, 0.0, 0.002, "m")
            if act.has("hysteresis_m")
            else None,
            pretension_m=act.number("pretension_m", 0.0, 0.0, 0.002, "m")
            if act.has("pretension_m")
            else None,
        ),
        environment=EnvironmentSpec(
            floor_z_m=env.number("floor_z_m", -0.08, -2.0, 0.0, "m"),
            floor_rgba=env.vector("floor_rgba", 4, (0.42, 0.45, 0.48, 1), 0, 1),  # type: ignore[arg-type]
        ),
    )


def _resolve_path(name_or_path: str | pathlib.Path) -> tuple[pathlib.Path, str | None]:
    text = str(name_or_path)
    variant = None
    is_path = isinstance(name_or_path, pathlib.Path) or "/" in text or text.endswith(".toml")
    if not is_path and ":" in text:
        text, variant = text.split(":", 1)
    if is_path:
        return pathlib.Path(text), variant
    if text not in list_scenes():
        raise ValueError(
            f"unknown scene {text!r}; built-in scenes: {list_scenes()} (or give a path to a .toml)"
        )
    return SCENES_DIR / f"{text}.toml", variant


def load_scene(name_or_path: str | pathlib.Path, variant: str | None = None) -> Scene:
    """Load a built-in scene by name (``"free"``, ``"deformable_object:clamped"``) or a ``.toml`` path.

    Args:
        name_or_path: Built-in name, optionally ``name:variant``, or a path to a scene file.
        variant: Variant to apply (overrides the ``:variant`` suffix and ``default_variant``).

    Raises:
        SceneError: The file is malformed (the message names file, key and expectation).
        ValueError: Unknown built-in name. FileNotFoundError: no such file.
    """
    path, suffix_variant = _resolve_path(name_or_path)
    file = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(file, "<syntax>", f"valid TOML ({exc})") from None
    top = Reader(raw, file)
    top.check_keys(TOP_KEYS)
    variants = top.table("variants")
    names = tuple(variants.data)
    chosen = (
        variant
        or suffix_variant
        or (top.string("default_variant") if top.has("default_variant") else None)
    )
    description = top.string("description", "")
    if chosen is not None:
        if chosen not in names:
            raise top.error("variants", f"a variant named {chosen!r} (available: {list(names)})")
        v = variants.table(chosen)
        v.check_keys(("description", *RESOLVED_KEYS))
        if v.has("description"):
            description = f"{description} [{v.string('description')}]"
        raw = apply_override(
            raw, Reader({k: x for k, x in v.data.items() if k != "description"}, file, v.path)
        )
    default_robot = top.string("robot", "cm3", ROBOTS)
    per_robot = Reader(raw, file).table("per_robot")
    per_robot.check_keys(ROBOTS)
    base = {k: v for k, v in raw.items() if k in RESOLVED_KEYS and k != "per_robot"}
    configs = {}
    for robot in ROBOTS:
        over = per_robot.table(robot)
        over.check_keys(RESOLVED_KEYS[1:])
        configs[robot] = _config(Reader(apply_override(base, over), file), robot, path.parent)
    stem = path.stem
    return Scene(
        name=f"{stem}:{chosen}" if chosen else stem,
        file=file,
        description=description,
        default_robot=default_robot,
        variant=chosen,
        variants=names,
        configs=configs,
    )
