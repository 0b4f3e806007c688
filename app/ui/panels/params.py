"""The *Params* tab: β, Ĵ(0) mode and scale, step bounds, ε and the filter rate Λ.

A form: values are sent together with *Apply* (``SetParams``); the block above the form
shows the values the engine is using now.
"""

from __future__ import annotations

import html
import math
from typing import Any

import viser

from app.backend.engine import commands as c
from app.ui.client import ClientSession

J0_MODES = ("ones", "scaled", "identity", "probe")


def parse_step_max(text: str, n: int) -> tuple[float, ...]:
    """``"0.01, 0.01, 0.02"`` -> a tuple of ``n`` positive finite floats.

    Raises:
        ValueError: with an operator-readable message.
    """
    parts = [p for p in str(text).replace(";", ",").split(",") if p.strip()]
    if len(parts) != n:
        raise ValueError(f"step bounds need {n} comma-separated numbers, got {len(parts)}")
    out = []
    for p in parts:
        try:
            x = float(p)
        except ValueError:
            raise ValueError(f"step bound {p.strip()!r} is not a number") from None
        if not (math.isfinite(x) and x > 0):
            raise ValueError(f"step bounds must be finite and > 0, got {p.strip()!r}")
        out.append(x)
    return tuple(out)


def params_command(values: dict[str, Any], n: int, source: str) -> c.SetParams:
    """``SetParams`` from the form's raw values (``beta``, ``j0_mode``, ``j0_scale``,
    ``step_max`` text, ``eps_px``, ``filter_lambda``).

    Raises:
        ValueError: naming the first bad field.
    """

    def num(name: str, lo: float, hi: float, *, open_lo: bool = False) -> float:
        try:
            x = float(values[name])
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number, got {values[name]!r}") from None
        ok = math.isfinite(x) and (x > lo if open_lo else x >= lo) and x <= hi
        if not ok:
            raise ValueError(
                f"{name} must be in {'(' if open_lo else '['}{lo:g}, {hi:g}], got {x:g}"
            )
        return x

    mode = values["j0_mode"]
    if mode not in J0_MODES:
        raise ValueError(f"j0_mode must be one of {J0_MODES}, got {mode!r}")
    scale = num("j0_scale", -1e6, 1e6)
    if scale == 0.0:
        raise ValueError("j0_scale must be non-zero")
    return c.SetParams(
        beta=num("beta", 0.0, 1.0),
        j0_mode=mode,
        j0_scale=scale,
        step_max=parse_step_max(values["step_max"], n),
        eps_px=num("eps_px", 0.0, 1e3),
        filter_lambda=num("filter_lambda", 0.0, 1e3, open_lo=True),
        source=source,
    )


def current_params_html(cfg: Any) -> str:
    """The engine's current parameters as a small table."""
    rows = [
        ("β", f"{cfg.beta:g}"),
        ("Ĵ(0)", f"{cfg.j0.mode} × {cfg.j0.scale:g}"),
        ("Δθmax", ", ".join(f"{x:g}" for x in (cfg.step_max or ()))),
        ("ε", f"{cfg.eps:g} px"),
        ("Λ", f"{cfg.filter_lambda:g} 1/s"),
        ("QP", str(cfg.qp_backend)),
    ]
    body = "".join(
        f"<tr><td style='color:#868e96;padding-right:8px'>{k}</td>"
        f"<td data-param='{k}'>{html.escape(v)}</td></tr>"
        for k, v in rows
    )
    return f"<div style='font-size:0.85em'><b>Current</b><table>{body}</table></div>"


def build_params_tab(gui: viser.GuiApi, s: ClientSession) -> None:
    """Add the parameter form to ``gui``; the *current* block refreshes with the status tick."""
    snap = s.console.engine.snapshot(events=0)
    cfg = snap.controller_config
    n = len(snap.joint_names)
    current = gui.add_html(current_params_html(cfg))
    with gui.add_form("Controller parameters") as form:
        beta = gui.add_number("β (Broyden rate)", cfg.beta, min=0.0, max=1.0, step=0.01)
        j0_mode = gui.add_dropdown(
            "Ĵ(0) mode", J0_MODES, initial_value=cfg.j0.mode if cfg.j0.mode in J0_MODES else "ones"
        )
        j0_scale = gui.add_number("Ĵ(0) scale", cfg.j0.scale, step=0.1)
        step_max = gui.add_text(
            "Δθmax per joint", ", ".join(f"{x:g}" for x in (cfg.step_max or (0.01,) * n))
        )
        eps = gui.add_number("ε (px)", cfg.eps, min=0.0, step=0.1)
        lam = gui.add_number("Λ filter (1/s)", cfg.filter_lambda, step=0.1)
        apply = gui.add_button("Apply parameters", color="blue")
    apply.on_click(lambda _: form.submit())

    @form.on_submit
    def _(_: Any) -> None:
        raw = {
            "beta": beta.value,
            "j0_mode": j0_mode.value,
            "j0_scale": j0_scale.value,
            "step_max": step_max.value,
            "eps_px": eps.value,
            "filter_lambda": lam.value,
        }
        try:
            cmd = params_command(raw, n, s.source)
        except ValueError as exc:
            s.notify("Parameters refused", f"{exc}; nothing was changed.", "error", 8)
            return
        s.submit(cmd, ok="=")

    s.register(beta, j0_mode, j0_scale, step_max, eps, lam, apply)
    last = [None]

    def refresh(_: Any) -> None:
        cfg_now = s.console.engine.snapshot(events=0).controller_config
        if cfg_now is not last[0]:
            last[0] = cfg_now
            current.content = current_params_html(cfg_now)

    s.refreshers.append(refresh)
