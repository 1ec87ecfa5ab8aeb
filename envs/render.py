"""The ``rgb_array`` frame of the maintenance environments: PI, seat RMS and actions so far."""

from __future__ import annotations

import numpy as np

_ACTION_STYLE = {1: ("SM", "C2"), 2: ("CM", "C1"), 3: ("rebuild", "C3")}
_GL_FAILED: list[bool] = []
"""Set once a truck frame has failed for want of OpenGL: later frames do not try again (with
``MUJOCO_GL=glfw`` on a machine without a display a second try aborted the process)."""


def history_chart(
    history: list[tuple[int, float, float, int]],
    horizon_h: int,
    width_px: int = 640,
    height_px: int = 400,
) -> np.ndarray:
    """A chart of ``(age_h, pi, rms, action)`` per step as an (H, W, 3) uint8 array."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    age, pi, rms, action = (np.array(v) for v in zip(*history, strict=True))
    fig, (ax_pi, ax_rms) = plt.subplots(
        2, 1, figsize=(width_px / 100, height_px / 100), dpi=100, sharex=True
    )
    ax_pi.plot(age, pi, lw=0.8)
    ax_pi.set_ylabel("PI")
    ax_rms.plot(age, rms, lw=0.8, color="C3")
    ax_rms.set_ylabel("seat RMS m/s²")
    ax_rms.set_xlabel("working hours")
    ax_rms.set_xlim(0, horizon_h)
    for code, (label, color) in _ACTION_STYLE.items():
        when = age[action == code]
        if len(when):
            ax_pi.plot(when, pi[action == code], "|", color=color, label=label)
    if ax_pi.get_legend_handles_labels()[0]:
        ax_pi.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()  # type: ignore[attr-defined]
    plt.close(fig)
    return frame


def with_truck_frame(chart: np.ndarray, truck: object, pi: float) -> np.ndarray:
    """The chart with a frame of the truck (struts at this PI, 1 s into a pass) below it, where
    OpenGL is available (``MUJOCO_GL=egl`` or ``osmesa``); the chart alone otherwise."""
    from hislo.sims.maintenance import PI_SCORED_RANGE

    if _GL_FAILED:
        return chart
    try:
        p = float(np.clip(pi, *PI_SCORED_RANGE))
        model = truck.strut_model  # type: ignore[attr-defined]
        variant = model.variant(model.state(np.array([p]), 0.0)[0])
        frame = truck.render(variant, at_s=1.0, height=240, width=chart.shape[1])  # type: ignore[attr-defined]
    except Exception:  # no GL context on this machine: the chart is the whole frame
        _GL_FAILED.append(True)
        return chart
    return np.concatenate([chart, frame.astype(np.uint8)], axis=0)
