"""Figures of ``qtrhlog reproduce``: thesis figs. 3.3, 5.1, 5.3-5.9, 6.1-6.9 plus eqs. 5.14 and 5.38,
drawn from the data :mod:`qtrhlog.reproduce` computed (never recomputing).

Each builder takes the chapter data records (duck-typed: arrays and attributes documented in
:mod:`qtrhlog.reproduce.ch5` / :mod:`qtrhlog.reproduce.ch6`) and returns
:class:`~qtrhlog.report.figures.Figure` objects (section ``"ch3"``, ``"ch5"`` or ``"ch6"``).
Position runs that diverge are drawn with the y axis limited to ±5 m so the converging runs stay
readable; the caption says so.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from qtrhlog.report.decimate import minmax_envelope
from qtrhlog.report.figures import Figure
from qtrhlog.report.style import AXIS_COLOURS, SERIES_COLOURS, new_figure, png_bytes, styled

POS_YLIM_M = 5.0
EULER = ("roll φ", "pitch θ", "yaw ψ")


def _fig(key: str, section: str, title: str, caption: str, draw: Callable[[], Any]) -> Figure:
    with styled():
        f = draw()
        png = png_bytes(f)
    return Figure(key=key, section=section, title=title, caption=caption, png=png)


def fig3_3(ch5: Any) -> Figure:
    s = ch5.step

    def draw() -> Any:
        f = new_figure(2, height_per_row_in=2.2)
        a, b = f.axes
        a.plot(s.t_s, s.continuous, color="k", lw=1.6, label="continuous (eq. 3.11)")
        a.plot(s.t_s, s.corrected, "o", ms=2.5, color=SERIES_COLOURS[0], label="ZOH eq. 3.13, corrected C")
        a.plot(s.t_s, s.printed, color=SERIES_COLOURS[1], label="ZOH eq. 3.13, printed C")
        a.set_ylim(-0.5, 1.6 * float(np.max(s.continuous)))
        a.set_ylabel("φ [rad]")
        a.legend(loc="upper left")
        b.semilogy(
            s.t_s, np.abs(s.printed - s.continuous) + 1e-18, color=SERIES_COLOURS[1], label="printed C"
        )
        b.semilogy(
            s.t_s, np.abs(s.corrected - s.continuous) + 1e-18, color=SERIES_COLOURS[0], label="corrected C"
        )
        b.set_ylabel("|discrete − continuous| [rad]")
        b.set_xlabel("t [s]")
        b.legend(loc="center right")
        return f

    return _fig(
        "fig3_3_zoh_step",
        "ch3",
        "Fig. 3.3: discrete (ZOH) vs continuous step response",
        "Unit step of "
        "u2_ref through eq. 3.11 (l/Ix = 0.3/0.0324, τ = 0.1 s) and through eq. 3.13 at T = 0.01 s with the "
        "printed and the corrected coefficient C (y axis of the top panel clipped).",
        draw,
    )


def fig5_1(ch5: Any) -> Figure:
    def draw() -> Any:
        f = new_figure(1, height_per_row_in=3.2, width_in=6.5)
        ax = f.axes[0]
        for k in range(ch5.locus.shape[1]):
            ax.plot(ch5.locus[:, k].real, ch5.locus[:, k].imag, color=SERIES_COLOURS[k])
        ax.plot([0, 0, -10], [0, 0, 0], "x", color="k", ms=8, label="open-loop poles")
        ax.axvline(0, color="#888", lw=0.8)
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [1/s]")
        ax.legend()
        return f

    return _fig(
        "fig5_1_root_locus",
        "ch5",
        "Fig. 5.1: root locus of proportional-only feedback",
        "Poles of Ix·τ·s³ + Ix·s² + l·K for K = 1e-3..1e2: two branches always in the right half-plane.",
        draw,
    )


def fig5_3(ch5: Any) -> Figure:
    def draw() -> Any:
        f = new_figure(1, height_per_row_in=3.2, width_in=6.5)
        ax = f.axes[0]
        sc = None
        for k in range(3):
            sc = ax.scatter(
                ch5.map_poles[:, k].real, ch5.map_poles[:, k].imag, c=ch5.map_kp, s=12, cmap="viridis"
            )
        ax.axvline(0, color="#888", lw=0.8)
        f.colorbar(sc, ax=ax, label="Kp")
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [1/s]")
        return f

    return _fig(
        "fig5_3_pole_map",
        "ch5",
        "Fig. 5.3: pole map, Kd = 0.3, Kp = 0.1..3",
        "Closed-loop poles of eq. 5.3; the complex pair reaches the imaginary axis at Kp = Kd/τ = 3.",
        draw,
    )


def _surface(key: str, title: str, surf: Any, best: Any) -> Figure:
    def draw() -> Any:
        from matplotlib.figure import Figure as MplFigure

        f = MplFigure(figsize=(7.5, 5.2), layout="constrained")
        ax = f.add_subplot(projection="3d")
        KP, KD = np.meshgrid(surf.kp, surf.kd)
        ax.plot_surface(KP, KD, np.clip(surf.sigma, None, 2.0), cmap="viridis", linewidth=0, antialiased=True)
        ax.scatter([best.kp], [best.kd], [best.sigma], color="r", s=30, label=f"optimum σ = {best.sigma:.3f}")
        ax.set_xlabel("Kp")
        ax.set_ylabel("Kd")
        ax.set_zlabel("dominant Re s [1/s]")
        ax.legend(loc="upper left")
        return f

    return _fig(
        key,
        "ch5",
        title,
        f"Real part of the right-most pole of eq. 5.{3 if surf.kdd == 0 else 7} "
        f"(Kdd = {surf.kdd:g}) over the grid (clipped at +2); red: the optimiser's result "
        f"(Kp = {best.kp:.3f}, Kd = {best.kd:.3f}; the minimum is attained along a curve).",
        draw,
    )


def _curve(key: str, title: str, c: Any) -> Figure:
    def draw() -> Any:
        f = new_figure(2, height_per_row_in=2.2)
        a, b = f.axes
        a.plot(c.kd, c.kp, color=SERIES_COLOURS[0])
        a.set_ylabel("Kp")
        for k in range(3):
            b.plot(c.kd, c.poles[:, k].real, ".-", color=SERIES_COLOURS[k], label=f"pole {k + 1}")
        b.set_ylabel("Re s [1/s]")
        b.set_xlabel("Kd")
        b.legend()
        return f

    return _fig(
        key,
        "ch5",
        title,
        f"For each Kd the Kp minimising the spread of the three poles' real parts "
        f"(Kdd = {c.kdd:g}); bottom: those real parts.",
        draw,
    )


def fig5_38(ch5: Any) -> Figure:
    def draw() -> Any:
        f = new_figure(1, height_per_row_in=2.8)
        ax = f.axes[0]
        ax.plot(ch5.dl, ch5.dl_max_real, color=SERIES_COLOURS[0])
        ax.axhline(0, color="#888", lw=0.8)
        iv = ch5.dl_interval
        if iv is not None:
            ax.axvspan(iv.low, min(iv.high, float(ch5.dl[-1])), color="#e5f5ec", label="stable")
        ax.set_xlabel("d_l [N·s]")
        ax.set_ylabel("max Re λ [1/s]")
        ax.legend()
        return f

    return _fig(
        "eq5_38_dl_range",
        "ch5",
        "Eq. 5.38: stability of the QTRH one-axis regulator in d_l",
        "Right-most eigenvalue of eq. 5.38 (Iy = 1, Kpr = 10, Kdr = 8, Kpx' = 1, g = 9.81) against d_l.",
        draw,
    )


def fig5_14(ch5: Any) -> Figure:
    r = ch5.lyap

    def draw() -> Any:
        f = new_figure(3, height_per_row_in=1.8)
        a, b, c = f.axes
        for k, i in enumerate((0, 2, 4)):
            a.plot(r.t_s, r.state[:, i], color=AXIS_COLOURS[k], label=EULER[k])
        a.set_ylabel("angle [rad]")
        a.legend()
        b.plot(r.t_s, r.L, color="k")
        b.set_ylabel("L")
        c.plot(r.t_s, r.L_dot, color=SERIES_COLOURS[1])
        c.set_ylabel("dL/dt")
        c.set_xlabel("t [s]")
        return f

    return _fig(
        "eq5_14_lyapunov",
        "ch5",
        "Eq. 5.13 (corrected): Lyapunov law, L and dL/dt",
        "Eq. 5.9 under eq. 5.13 from (1, 0.9, −1) rad, no actuator lag; dL/dt stays ≤ 0 (eq. 5.14).",
        draw,
    )


def _sweep(key: str, title: str, caption: str, panels: list[tuple[str, Any]]) -> Figure:
    def draw() -> Any:
        f = new_figure(len(panels), height_per_row_in=2.2)
        for ax, (name, runs) in zip(f.axes, panels, strict=True):
            for k, r in enumerate(runs):
                ax.plot(
                    r.t_s,
                    r.euler_rad[:, 0],
                    color=SERIES_COLOURS[k],
                    label=f"kp = {r.config['kp'].rstrip('0').rstrip('.')}, 2 % {r.settling_s:.2f} s",
                )
            ax.set_ylabel("roll φ [rad]")
            ax.set_title(name, loc="left")
            ax.legend()
        f.axes[-1].set_xlabel("t [s]")
        return f

    return _fig(key, "ch6", title, caption, draw)


def _three(key: str, title: str, caption: str, panels: list[tuple[str, Any]]) -> Figure:
    def draw() -> Any:
        f = new_figure(len(panels), height_per_row_in=2.2)
        for ax, (name, r) in zip(f.axes, panels, strict=True):
            for k in range(3):
                ax.plot(r.t_s, r.euler_rad[:, k], color=AXIS_COLOURS[k], label=EULER[k])
            ax.set_title(f"{name} (2 % {r.settling_s:.2f} s)", loc="left")
            ax.set_ylabel("[rad]")
            ax.legend()
        f.axes[-1].set_xlabel("t [s]")
        return f

    return _fig(key, "ch6", title, caption, draw)


def _position(key: str, title: str, caption: str, runs: list[Any]) -> Figure:
    def draw() -> Any:
        f = new_figure(len(runs), height_per_row_in=2.2)
        for ax, r in zip(f.axes, runs, strict=True):
            ax.plot(*minmax_envelope(r.t_s, r.position_W_m[:, 0]), color=AXIS_COLOURS[0], label="X")
            ax.plot(*minmax_envelope(r.t_s, r.position_W_m[:, 1]), color=AXIS_COLOURS[1], label="Y")
            verdict = (
                f"stable, 2 % {r.settling_s:.1f} s"
                if r.stable
                else f"unstable, growth {r.growth_rate_1_s:.3f} 1/s"
            )
            ax.set_title(f"{r.label}: {verdict}", loc="left")
            ax.set_ylabel("[m]")
            ax.set_ylim(-POS_YLIM_M, POS_YLIM_M)
            ax.legend(loc="upper right")
        f.axes[-1].set_xlabel("t [s]")
        return f

    return _fig(key, "ch6", title, caption + f" (y axis limited to ±{POS_YLIM_M:g} m).", draw)


def fig6_6(runs: list[Any]) -> Figure:
    def draw() -> Any:
        f = new_figure(len(runs), height_per_row_in=2.2)
        for ax, r in zip(f.axes, runs, strict=True):
            ax.plot(r.t_s, np.degrees(r.euler_rad[:, 0]), color=AXIS_COLOURS[0], label="roll φ")
            ax.plot(r.t_s, np.degrees(r.roll_ref_rad), "--", color="k", label="φ_ref (eq. 5.26 corrected)")
            ax.set_title(r.label, loc="left")
            ax.set_ylabel("[deg]")
            ax.set_xlim(0, 30)
            ax.legend(loc="upper right")
        f.axes[-1].set_xlabel("t [s]")
        return f

    return _fig(
        "fig6_6_roll_tracking",
        "ch6",
        "Fig. 6.6: roll tracking in the position regulator",
        "Roll against its reference from the outer loop, KdX = 2.7 deg·s/m, first 30 s.",
        draw,
    )


def build_reproduce_figures(ch5: Any, ch6: Any) -> list[Figure]:
    """Every figure of the reproduction report, in thesis order."""
    figs = [
        fig3_3(ch5),
        fig5_1(ch5),
        fig5_3(ch5),
        _surface(
            "fig5_4_dominant_surface",
            "Fig. 5.4: dominant pole real part over (Kp, Kd), PD",
            ch5.surface,
            ch5.best,
        ),
        _curve(
            "fig5_5_6_equal_real",
            "Figs. 5.5-5.6: Kp(Kd) giving the closest real parts, and those poles",
            ch5.curve,
        ),
        _surface(
            "fig5_7_dominant_surface_kdd",
            "Fig. 5.7: dominant pole real part, Kdd = 0.1",
            ch5.surface_kdd,
            ch5.best_kdd,
        ),
        _curve(
            "fig5_8_9_equal_real_kdd",
            "Figs. 5.8-5.9: Kp(Kd) giving the closest real parts, Kdd = 0.1",
            ch5.curve_kdd,
        ),
        fig5_14(ch5),
        fig5_38(ch5),
        _sweep(
            "fig6_1_pd_sweep",
            "Fig. 6.1: PD regulator, kd = 3, kp = 3..6",
            "Roll from φ(0) = 1 rad, eq. 5.20 on the simulator (rigid body, rotor lag 0.1 s).",
            [("PD (eq. 5.20)", ch6.pd_sweep)],
        ),
        _three(
            "fig6_2_pd_three_axis",
            "Fig. 6.2: PD regulator from (1, 0.9, −1) rad",
            "kp = kd = 3.",
            [("PD", ch6.pd_three_axis)],
        ),
        _sweep(
            "fig6_3_fl_sweep",
            "Fig. 6.3: feedback linearisation, kd = 3, kp = 3..6",
            "Eq. 5.16 with the gains read as torques (top) and as accelerations (bottom, ERRATA).",
            [(f"FL, {u} reading", ch6.fl_sweep[u]) for u in ("torque", "acceleration")],
        ),
        _three(
            "fig6_4_fl_three_axis",
            "Fig. 6.4: feedback linearisation from (1, 0.9, −1) rad",
            "kp = kd = 3, both gain readings.",
            [(f"FL, {u} reading", ch6.fl_three_axis[u]) for u in ("torque", "acceleration")],
        ),
    ]
    pos = ch6.position
    for key, stem, title, cap in (
        (
            "fig6_5_position_kd2_7",
            "fig6.5-position-kd2.7",
            "Fig. 6.5: position regulator, KdX = 2.7 deg·s/m",
            "Classic frame from (−1.1, 0.9) m, FL inner loop kp = 7, kd = 5, both readings",
        ),
        (
            "fig6_7_position_kd0_3",
            "fig6.7-position-kd0.3",
            "Fig. 6.7: position regulator, KdX = 0.3 deg·s/m",
            "Classic frame, as fig. 6.5 with the smaller velocity gain",
        ),
        (
            "fig6_8_qtrh_kd0_3",
            "fig6.8-qtrh-kd0.3",
            "Fig. 6.8: QTRH, d_l = 0.2 N·s, KdX = 0.3 deg·s/m",
            "QTRH (β = 15°, d = 0.02·b) with the gains of fig. 6.7",
        ),
        (
            "fig6_9_qtrh_kd0",
            "fig6.9-qtrh-kd0",
            "Fig. 6.9: QTRH, d_l = 0.2 N·s, KdX = 0",
            "QTRH with no velocity feedback",
        ),
    ):
        figs.append(_position(key, title, cap, [pos[f"{stem}-{u}"] for u in ("torque", "acceleration")]))
        if stem == "fig6.5-position-kd2.7":
            figs.append(fig6_6([pos[f"{stem}-{u}"] for u in ("torque", "acceleration")]))
    return figs
