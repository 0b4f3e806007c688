"""The robots a session can be built on: the one list every robot choice reads.

The simulator (:mod:`sim.robots`) holds each robot's design, the dVRK bridge its joint map
(:data:`app.backend.crtk.session.ROBOT_JOINT_MAPS`), the presets its step bounds; the CLI
choices, the console's dropdown, the benchmarks and the scenes take the names from here.
"""

from __future__ import annotations

from typing import Literal, get_args

RobotName = Literal["endowrist5", "cm3"]
"""A robot's name, as the CLI's ``--robot`` takes it."""

ROBOTS: tuple[RobotName, ...] = get_args(RobotName)
"""Every robot, the default first: ``endowrist5`` (a wristed 5 mm snake tool, joint angles in
rad) and ``cm3`` (a tendon-driven continuum tool, tendon displacements in m)."""


def check_robot(name: str) -> RobotName:
    """``name`` when it is a known robot.

    Raises:
        ValueError: naming the robots there are.
    """
    if name not in ROBOTS:
        raise ValueError(f"robot must be one of {ROBOTS}, got {name!r}")
    return name
