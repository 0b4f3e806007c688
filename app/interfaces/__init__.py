"""The bottom layer: what an arm, a camera and a feature tracker must offer.

The session engine talks only to these protocols; the simulator (:mod:`sim`) and the dVRK
bridge (:mod:`app.backend.crtk`) implement them. This package imports nothing else of the
project.
"""
