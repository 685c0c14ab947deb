"""The figures of validation.md (matplotlib, Agg), drawn from the case records.

Sections of the two-balls runs go through ``tetcontact.io.figures.plot_section`` (the
run's own section figure), one file per formulation with one colour range.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tetcontact.validation.cases import ConvergenceStudy, HertzOutcome, TwoBallsComparison

__all__ = ["plot_hertz_force_radius", "plot_hertz_pressure", "plot_convergence",
           "plot_two_balls", "plot_two_balls_sections"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_hertz_force_radius(path: Path, outcomes: tuple[HertzOutcome, ...]) -> None:
    """F_FE against F_ref [N] and a_FE against sqrt(R d) [mm], every case and d."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 5))
    for o in outcomes:
        r, c = o.result, o.result.case
        ax[0].plot(np.array([row.f_ref for row in o.rows]), r.force, "o-", label=c.label)
        ax[1].plot(np.sqrt(c.R * r.d) * 1e3, r.radius * 1e3, "o-", label=c.label)
    m = max(float(np.nanmax([o.result.force.max() for o in outcomes])) * 1.1, 1.0)
    ax[0].plot([0, m], [0, m], "k--", label="F_FE = F_ref")
    ax[0].set_xlabel("reference F_ref: Hertz + body compliance + coupling [N]")
    ax[0].set_ylabel("FE contact force F_FE [N]")
    ax[0].set_title("force (raw Hertz comparison: table)")
    ax[1].plot([0, 11], [0, 11], "k--", label="a = sqrt(R d)")
    ax[1].set_xlabel("Hertz contact radius sqrt(R d) [mm]")
    ax[1].set_ylabel("FE contact radius sqrt(A/pi) [mm]")
    ax[1].set_title("contact radius")
    for a_ in ax:
        a_.grid(alpha=0.3)
        a_.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_hertz_pressure(path: Path, outcomes: list[HertzOutcome]) -> None:
    """Nodal pressures [MPa] against r [mm] at d = 1 mm, with the Hertz profile of F_ref
    and the fitted profile, one panel per case."""
    plt = _plt()
    ncol = min(2, len(outcomes))
    nrow = (len(outcomes) + ncol - 1) // ncol
    fig, axs = plt.subplots(nrow, ncol, figsize=(6 * ncol, 4 * nrow), squeeze=False)
    for ax_, o in zip(axs.ravel(), outcomes, strict=False):
        r, c = o.result, o.result.case
        k = int(np.argmin(np.abs(r.d - 1e-3)))
        row = o.rows[k]
        a = row.radius_hertz
        rr, p = r.pressure_r[k]
        ax_.plot(rr * 1e3, p / 1e6, ".", label="FE active nodes")
        x = np.linspace(0, a, 200)
        p0 = 3 * row.f_ref / (2 * np.pi * a ** 2)
        ax_.plot(x * 1e3, p0 * np.sqrt(1 - x ** 2 / a ** 2) / 1e6, "k-",
                 label="Hertz, p0 = 3 F_ref/(2 pi a^2), a = sqrt(Rd)")
        if np.isfinite(row.a_fit):
            x = np.linspace(0, row.a_fit, 200)
            ax_.plot(x * 1e3, row.p0_fit * np.sqrt(1 - x ** 2 / row.a_fit ** 2) / 1e6, "g:",
                     label="fit p0_fit sqrt(1 - r^2/a_fit^2)")
        ax_.set_title(f"{c.label}, d = {row.d * 1e3:g} mm", fontsize=9)
        ax_.set_xlabel("radius r from the pole [mm]")
        ax_.set_ylabel("contact pressure [MPa]")
        ax_.grid(alpha=0.3)
        ax_.legend(fontsize=7)
    for ax_ in axs.ravel()[len(outcomes):]:
        ax_.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_convergence(path: Path, conv: ConvergenceStudy) -> None:
    """Contact force at d = 1 mm [N] against h_c [mm] with the three references."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(conv.sizes * 1e3, conv.force, "o-", label="F_FE (tet10)")
    ax.axhline(conv.f_hertz, color="k", ls="--", label="Hertz (half-space)")
    ax.axhline(conv.f_body, color="0.5", ls=":", label="Hertz + body compliance")
    ax.axhline(conv.f_ref, color="g", ls=":", label="reference: Hertz + body + coupling")
    ax.set_xlabel("element size near the contact h_c [mm]")
    ax.set_ylabel("contact force at d = 1 mm [N]")
    ax.set_title("plane, tet10, nu = 0.3")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_two_balls(path: Path, tb: TwoBallsComparison) -> None:
    """|F_x| [N] and contact nodes against t [s] for both formulations."""
    plt = _plt()
    hp, hf = tb.paper.history, tb.frictionless.history
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(hp["time"], np.abs(hp["force_x"]), "o-", label="paper")
    ax[0].plot(hf["time"], np.abs(hf["force_x"]), "s-", label="frictionless")
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("|F_x| [N]")
    ax[0].legend()
    ax[1].plot(hp["time"], hp["contact_nodes"], "o-", label="paper")
    ax[1].plot(hf["time"], hf["contact_nodes"], "s-", label="frictionless")
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("contact nodes")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_two_balls_sections(folder: Path, tb: TwoBallsComparison) -> list[str]:
    """Both final sources (and the target) cut by z = 0, von Mises on one colour range
    (0 to the larger of the two 99th percentiles); returns the file names written."""
    from tetcontact.io.figures import plot_section

    runs = (tb.paper, tb.frictionless)
    vmax = max(float(np.percentile(r.von_mises, 99)) for r in runs)
    t_end = float(tb.paper.history["time"][-1])
    names = []
    for r in runs:
        name = f"two_balls_section_{r.formulation}.png"
        plot_section(folder / name, r.points, r.tets, r.von_mises, tb.target_points,
                     tb.target_tets, title=f"{r.formulation}, section z = 0, t = {t_end:g} s",
                     vm_range=(0.0, vmax))
        names.append(name)
    return names
