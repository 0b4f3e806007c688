"""A simulated dVRK on ROS 1 (``ddpmi dvrk-sim``): the PSM node, its physics, camera and
ground-truth topics, a ROS master and a rosbridge server for it and the tests."""
