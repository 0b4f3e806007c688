"""The CRTK bridge to the da Vinci Research Kit, and a simulated dVRK.

* :class:`CrtkArm` - the :class:`~app.interfaces.arm.Arm` protocol on a dVRK 2.x PSM over ROS 1
  (rospy) or rosbridge (roslibpy), with the bridge's own safety layer.
* :class:`RosImageCamera` - the :class:`~app.interfaces.camera.Camera` protocol on a ROS image topic.
* :func:`load_joint_map` - which PSM joints are the controller's inputs (TOML, ``jointmaps/``).
* :mod:`.simulated` - ``ddpmi dvrk-sim``, a simulated PSM backed by the MuJoCo robot (or a
  kinematic arm), and a rosbridge v2 server for it and the tests.
* ``python -m app.backend.crtk.smoke`` - the read-only check to run before any motion.

Nothing here imports ROS at import time: rospy and roslibpy load when a transport opens.
"""

from __future__ import annotations

from app.backend.crtk.config import CrtkConfig as CrtkConfig
from app.backend.crtk.config import SafetyConfig as SafetyConfig
from app.backend.crtk.crtk_arm import CrtkArm as CrtkArm
from app.backend.crtk.jointmap import JointMap as JointMap
from app.backend.crtk.jointmap import JointMapError as JointMapError
from app.backend.crtk.jointmap import load_joint_map as load_joint_map
from app.backend.crtk.ros_camera import RosImageCamera as RosImageCamera
from app.backend.crtk.ros_camera import RosImageCameraConfig as RosImageCameraConfig
from app.backend.crtk.session import CrtkSessionConfig as CrtkSessionConfig
from app.backend.crtk.session import crtk_factory as crtk_factory
