"""The bottom layer: what an arm, a camera and a feature tracker must offer.

The session engine talks only to these protocols; the simulator (:mod:`sim`) and the dVRK
bridge (:mod:`app.backend.crtk`) implement them. This package imports nothing else of the
project.

* :mod:`app.interfaces.arm`: :class:`Arm` (CRTK-shaped), its states, joint values and events;
* :mod:`app.interfaces.camera`: :class:`Camera` and its :class:`Frame`;
* :mod:`app.interfaces.tracker`: :class:`Tracker` and its per-point :class:`TrackResult`;
* :mod:`app.interfaces.features`: :class:`FeatureSource`, where the feature points come from;
* :mod:`app.interfaces.robots`: the robots a session can be built on.
"""
