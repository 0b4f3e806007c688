"""Kinematics of a dVRK 2.x PSM with its instrument: forward, Jacobian, inverse.

The chain is the dVRK 2.4 one (``share/kinematic/PSM.json`` then the tool's ``share/tool/*.json``,
both in the modified DH convention of Craig): yaw, pitch and insertion about the remote centre of
motion (the base frame's origin), then the instrument's roll and wrist, then the tool's tooltip
offset. Each link is ``RotX(alpha) TransX(a) RotZ(theta) TransZ(d)``; a revolute joint adds
``q + offset`` to ``theta``, a prismatic one to ``d``. Frames are the PSM's ``local`` frame (RCM
base, no base frame set), in metres.

Snake tools (400117) have two pitch and two yaw joints that one actuator each drives: the inverse
kinematics solves over the reduced joints (pitch1 = pitch2, yaw1 = yaw2) so its solutions keep
the pairs equal, as the dVRK's PID does.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

HALF_PI = 1.5708  # the dVRK's DH tables use this rounded value


@dataclasses.dataclass(frozen=True)
class Link:
    """One modified-DH link."""

    name: str
    """Joint name (dVRK >= 2.3)."""
    alpha: float
    """Twist about the previous x, rad."""
    a: float
    """Length along the previous x, m."""
    theta: float
    """Angle about z, rad."""
    d: float
    """Offset along z, m."""
    prismatic: bool = False
    """True for the insertion joint."""
    offset: float = 0.0
    """Added to the joint value, rad or m."""


#: The PSM's own three joints (dVRK 2.4 ``kinematic/PSM.json``).
PSM_LINKS = (
    Link("yaw", HALF_PI, 0.0, 0.0, 0.0, offset=HALF_PI),
    Link("pitch", -HALF_PI, 0.0, 0.0, 0.0, offset=-HALF_PI),
    Link("insertion", HALF_PI, 0.0, 0.0, 0.0, prismatic=True, offset=-0.4318),
)

#: 5 mm snake needle driver 400117 (``tool/NEEDLE_DRIVER_400117.json``).
SNAKE_400117_LINKS = (
    Link("roll", 0.0, 0.0, 0.0, 0.4024),
    Link("wrist_pitch1", -HALF_PI, 0.0, 0.0, 0.0, offset=-HALF_PI),
    Link("wrist_yaw1", -HALF_PI, 0.0034, 0.0, 0.0),
    Link("wrist_yaw2", 0.0, 0.0034, 0.0, 0.0),
    Link("wrist_pitch2", HALF_PI, 0.0034, 0.0, 0.0, offset=HALF_PI),
)
SNAKE_400117_TIP = np.array(
    [
        [0.7071, 0.7071, 0.0, 0.0],
        [0.0, 0.0, -1.0, -0.0171],
        [-0.7071, 0.7071, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)

#: 8 mm large needle driver 400006 (``tool/LARGE_NEEDLE_DRIVER_400006.json``).
LND_400006_LINKS = (
    Link("roll", 0.0, 0.0, 0.0, 0.4162),
    Link("wrist_pitch", -HALF_PI, 0.0, 0.0, 0.0, offset=-HALF_PI),
    Link("wrist_yaw", -HALF_PI, 0.0091, 0.0, 0.0, offset=-HALF_PI),
)
LND_400006_TIP = np.array(
    [[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


class IkResult(NamedTuple):
    """Outcome of :meth:`PsmKinematics.inverse`."""

    q: np.ndarray
    """Joint positions ``(N,)`` of the kinematic chain, within the limits."""
    ok: bool
    """True when the pose was reached within ``1e-5`` m and ``1e-4`` rad."""
    message: str
    """Why not, when ``ok`` is False."""


def _link_frame(link: Link, q: float) -> np.ndarray:
    theta = link.theta + (0.0 if link.prismatic else q + link.offset)
    d = link.d + (q + link.offset if link.prismatic else 0.0)
    ca, sa, ct, st = math.cos(link.alpha), math.sin(link.alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, link.a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def rotation_error(goal: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Axis-angle vector ``(3,)`` of ``goal @ current.T`` (base frame), rad."""
    r = goal @ current.T
    cos = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    angle = math.acos(cos)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-9:
        return 0.5 * axis
    if math.pi - angle < 1e-6:  # half-turn: axis from the symmetric part
        k = int(np.argmax(np.diag(r)))
        v = (r[:, k] + np.eye(3)[:, k]) / math.sqrt(2.0 * (1.0 + r[k, k]))
        return angle * v
    return angle * axis / (2.0 * math.sin(angle))


class PsmKinematics:
    """A PSM arm plus instrument chain.

    Args:
        links: The links in order (the PSM's three, then the tool's).
        tip: The tooltip offset after the last link, ``(4, 4)``.
        lower: Joint lower limits ``(N,)``, rad or m.
        upper: Joint upper limits ``(N,)``, rad or m.
        pairs: Index pairs ``(i, j)`` of joints kept equal (snake tools).
        tool: Name of the instrument (for messages and docs).
    """

    def __init__(
        self,
        links: tuple[Link, ...],
        tip: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        pairs: tuple[tuple[int, int], ...] = (),
        tool: str = "",
    ) -> None:
        u, _, vt = np.linalg.svd(tip[:3, :3])  # the tables' 0.7071 is not quite orthonormal
        self.tip = np.array(tip, float)
        self.tip[:3, :3] = u @ vt
        self.links, self.pairs, self.tool = links, pairs, tool
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        n = len(links)
        keep = [k for k in range(n) if k not in {j for _, j in pairs}]
        self._reduce = np.zeros((n, len(keep)))  # q = C r
        for col, k in enumerate(keep):
            self._reduce[k, col] = 1.0
        for i, j in pairs:
            self._reduce[j] = self._reduce[i]

    @property
    def names(self) -> tuple[str, ...]:
        """Joint names of the chain."""
        return tuple(link.name for link in self.links)

    def frames(self, q: np.ndarray) -> list[np.ndarray]:
        """Frame of each joint (its axis is z), then the tooltip frame; base frame, m."""
        t = np.eye(4)
        out = []
        for link, qi in zip(self.links, q, strict=True):
            t = t @ _link_frame(link, float(qi))
            out.append(t)
        out.append(t @ self.tip)
        return out

    def forward(self, q: np.ndarray, count: int | None = None) -> np.ndarray:
        """Pose ``(4, 4)`` of the tooltip (or of joint ``count``'s frame) in the base frame."""
        q = np.asarray(q, float)
        if count is not None and count < len(self.links):
            t = np.eye(4)
            for link, qi in zip(self.links[:count], q[:count], strict=True):
                t = t @ _link_frame(link, float(qi))
            return t
        return self.frames(q)[-1]

    def spatial_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian ``(6, N)`` of the tooltip in the base frame: rows (v, omega)."""
        frames = self.frames(np.asarray(q, float))
        p = frames[-1][:3, 3]
        jac = np.zeros((6, len(self.links)))
        for k, (link, f) in enumerate(zip(self.links, frames[:-1], strict=False)):
            z, o = f[:3, 2], f[:3, 3]
            if link.prismatic:
                jac[:3, k] = z
            else:
                jac[:3, k] = np.cross(z, p - o)
                jac[3:, k] = z
        return jac

    def body_jacobian(self, q: np.ndarray) -> np.ndarray:
        """The tooltip's Jacobian ``(6, N)`` with both rows expressed in the tooltip frame."""
        r = self.forward(q)[:3, :3]
        jac = self.spatial_jacobian(q)
        return np.vstack([r.T @ jac[:3], r.T @ jac[3:]])

    def inverse(self, goal: np.ndarray, reference: np.ndarray, iterations: int = 200) -> IkResult:
        """Joint positions that put the tooltip at ``goal`` ``(4, 4)``, starting at ``reference``.

        Damped least squares over the reduced joints (pairs equal), clipped to the limits at
        every step; the roll joint is kept within one turn of ``reference``.
        """
        c = self._reduce
        q = np.clip(np.asarray(reference, float), self.lower, self.upper)
        for i, j in self.pairs:
            q[i] = q[j] = 0.5 * (q[i] + q[j])
        r = np.linalg.lstsq(c, q, rcond=None)[0]
        lo = np.linalg.lstsq(c, self.lower, rcond=None)[0]
        hi = np.linalg.lstsq(c, self.upper, rcond=None)[0]
        weight = np.array([1.0, 1.0, 1.0, 0.05, 0.05, 0.05])  # m vs rad: 1 rad ~ 5 cm
        err = np.inf
        for _ in range(iterations):
            pose = self.forward(c @ r)
            e = np.concatenate(
                [goal[:3, 3] - pose[:3, 3], rotation_error(goal[:3, :3], pose[:3, :3])]
            )
            if np.max(np.abs(e[:3])) < 1e-5 and np.max(np.abs(e[3:])) < 1e-4:
                return IkResult(c @ r, True, "")
            jr = (self.spatial_jacobian(c @ r) @ c) * weight[:, None]
            damping = 1e-6 + 1e-3 * float(np.dot(e * weight, e * weight))
            step = jr.T @ np.linalg.solve(jr @ jr.T + damping * np.eye(6), e * weight)
            r = np.clip(r + step, lo, hi)
            err = float(np.linalg.norm(e[:3]))
        return IkResult(c @ r, False, f"inverse kinematics did not converge ({err * 1e3:.2f} mm)")


def psm_kinematics(
    names: tuple[str, ...], lower: np.ndarray, upper: np.ndarray
) -> PsmKinematics | None:
    """The chain for a joint map's joints, or None when no known instrument matches."""
    index = {n: k for k, n in enumerate(names)}
    for links, tip, tool in (
        (SNAKE_400117_LINKS, SNAKE_400117_TIP, "5MM_NEEDLE_DRIVER_400117"),
        (LND_400006_LINKS, LND_400006_TIP, "LARGE_NEEDLE_DRIVER_400006"),
    ):
        chain = PSM_LINKS + links
        if tuple(names) == tuple(link.name for link in chain):
            pairs = ((4, 7), (5, 6)) if len(chain) == 8 else ()
            rows = [index[link.name] for link in chain]
            return PsmKinematics(chain, tip, lower[rows], upper[rows], pairs, tool)
    return None
