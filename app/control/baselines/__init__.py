"""Baseline controllers for the benchmark, each implementing :class:`app.control.Controller`.

* ``yip2014``: Yip & Camarillo's model-less control (:mod:`.yip2014`);
* ``oracle``: DD-PMI's step with the true Jacobian (:mod:`.oracle`);
* ``pmd``: DD-PMI's step with a nominal model's Jacobian (:mod:`.pmd`).

Pure numpy / DAQP: the true and modelled Jacobians are passed in as callables.
"""

from __future__ import annotations

from app.control.baselines.known_jacobian import JacobianFn as JacobianFn
from app.control.baselines.known_jacobian import KnownJacobianController as KnownJacobianController
from app.control.baselines.oracle import oracle_controller as oracle_controller
from app.control.baselines.pmd import model_jacobian as model_jacobian
from app.control.baselines.pmd import pmd_controller as pmd_controller
from app.control.baselines.yip2014 import YipCamarilloController as YipCamarilloController
from app.control.baselines.yip_config import YipConfig as YipConfig
from app.control.baselines.yip_config import yip_config_from as yip_config_from
