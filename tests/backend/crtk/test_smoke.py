"""The read-only smoke test passes on a healthy arm, fails on a wrong one, publishes nothing."""

from __future__ import annotations

import pytest

from app.backend.crtk.smoke import SmokeArgs, run_checks
from app.backend.crtk.transport_ros1 import Ros1Transport

pytestmark = pytest.mark.ros


class ReadOnly(Ros1Transport):
    """A transport that fails the test if anything tries to advertise."""

    def advertise(self, *args, **kwargs):  # noqa: ANN002, ANN003, ANN201
        raise AssertionError(f"the smoke test advertised {args}")


def by_name(checks) -> dict[str, str]:
    return {c.name: c.status for c in checks}


def test_smoke_passes_on_a_healthy_arm(psm, arm_ns, ros_master) -> None:
    psm(joint_names="outer")
    # the rate floor is a figure of the machine (a loaded CI box publishes slower), not of
    # the arm's health: judged by `python -m app.backend.crtk.smoke` on the lab machine
    args = SmokeArgs(arm=arm_ns, duration_s=0.6, min_rate_hz=0.0)
    checks = run_checks(ReadOnly(ros_master.uri), args)
    status = by_name(checks)
    assert set(status.values()) == {"pass"}, checks
    assert "measured_js rate" in status and "setpoint_js rate" in status
    detail = {c.name: c.detail for c in checks}
    assert "2.0-2.2 (outer_*)" in detail["measured_js joint names"]
    assert "DISABLED" in detail["operating_state"]


def test_smoke_fails_on_a_wrong_tool_or_namespace(psm, arm_ns, ros_master) -> None:
    psm(joint_map="needle_driver8mm")
    status = by_name(run_checks(ReadOnly(ros_master.uri), SmokeArgs(arm=arm_ns, duration_s=0.4)))
    assert status["measured_js joint names"] == "fail"
    status = by_name(
        run_checks(ReadOnly(ros_master.uri), SmokeArgs(arm=arm_ns + "x", duration_s=0.2))
    )
    assert status["measured_js received"] == "fail" and status["operating_state"] == "fail"
