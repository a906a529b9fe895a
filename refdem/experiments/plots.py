"""Pictures and files of experiments: beside the experiments, outside their physics classes.

* :func:`plot_funnel_profile` — the funnel test's pile in side view with both angles (PNG);
* :func:`plot_lifted_cylinder` — the lifted-cylinder heap in side view with both angles (PNG);
* :func:`write_vtk` — an experiment run's final state and snapshots as legacy VTK files;
* :func:`plot_pile` — side view of any pile on a disc (the demo's);
* :func:`plot_drum_side` — a :class:`~refdem.experiments.RotatingDrum` sample in side view
  (x–z) with its binned surface and fitted line (PNG);
* :func:`plot_drum_angle` — the drum's sampled angle against time (PNG).

matplotlib is imported inside each function (the Agg backend: files, no window).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from refdem.experiments.pile_scene import pile_profile


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_funnel_profile(experiment, obs, path: str | Path) -> Path:
    """PNG of a :class:`~refdem.experiments.FunnelRepose` pile's side profile (all azimuths
    folded onto r ≥ 0) with the surface-fit and Eq. 1 angles; ``obs`` must hold its result."""
    plt = _pyplot()
    ex = experiment
    res = _result(obs)
    x = res.final["x"]
    m = ex.measure(res)
    r = np.hypot(x[:, 0], x[:, 1])
    Rd = 0.5 * ex.disc_diameter
    near = x[:, 2] < ex.drop_height
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.scatter(1e3 * r[near], 1e3 * x[near, 2], s=3, c="0.6", label="particle centres")
    ax.plot(1e3 * m.surface_r, 1e3 * m.surface_z, "b.", ms=4, label="surface points used in the fit")
    rr = np.linspace(0, Rd, 50)
    ax.plot(1e3 * rr, 1e3 * (m.fit_intercept - rr * math.tan(math.radians(m.angle_fit_deg))), "b-",
            label=f"surface fit: {m.angle_fit_deg:.1f}°")
    ax.plot([0, 1e3 * Rd], [1e3 * m.height, 0], "r--", label=f"Eq. 1 (height): {m.angle_height_deg:.1f}°")
    ax.plot([0, 1e3 * Rd], [0, 0], "k-", lw=3)
    ax.set_xlim(0, 1e3 * (Rd + 2 * ex.d))
    ax.set_ylim(0, max(1e3 * m.height * 1.3, 10))
    ax.set_xlabel("distance from the axis (mm)")
    ax.set_ylabel("height above the sump (mm)")
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"funnel test, d = {1e3 * ex.d:g} mm, {obs['particles_on_disc']} particles "
                 f"({obs.info['backend']}, seed {obs.info['seed']})", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_vtk(obs, folder: str | Path) -> list[Path]:
    """The final state, and the recorded frames if any (``FunnelRepose(snapshot_every=…)``),
    (``LiftedCylinder(snapshot_every=…)`` too) as legacy VTK files; ParaView opens the numbered ``snapshot_*.vtk`` files as one time
    series.  ``obs`` must hold its result (a fresh run's Observables, not one read from JSON)."""
    from refdem.output import write_vtk_particles

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    res = _result(obs)
    paths = [write_vtk_particles(folder / "final.vtk", res.final)]
    for k, frame in enumerate(res.frames):
        paths.append(write_vtk_particles(folder / f"snapshot_{k:05d}.vtk", frame))
    return paths


def _result(obs):
    if getattr(obs, "result", None) is None:
        raise ValueError("these Observables carry no SimulationResult (read back from JSON?); "
                         "pictures need the run's own Observables")
    return obs.result


def plot_pile(result, path) -> None:
    """Side view of a pile: every particle at (distance from the axis, height), and the
    outline of the highest particle per radial bin."""
    plt = _pyplot()
    x = result.final["x"]
    r = np.hypot(x[:, 0], x[:, 1])
    centre, h = pile_profile(result)
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.scatter(1e3 * r, 1e3 * x[:, 2], s=4, alpha=0.5, label="particle centres")
    ax.plot(1e3 * centre, 1e3 * h, "k-", lw=1.5, label="top of pile (max z + R per bin)")
    ax.set_xlabel("distance from axis (mm)")
    ax.set_ylabel("height (mm)")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{len(x)} particles at t = {result.time:.2f} s ({result.backend})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _drum_sample(experiment, obs, which):
    t, samples = experiment.samples(_result(obs))
    if not samples:
        raise ValueError("this run has no samples of the measured revolution")
    k = len(samples) - 1 if which is None else int(which)
    return t, samples, k, experiment.sample_frames(_result(obs))[k]


def plot_drum_side(experiment, obs, path: str | Path, which: int | None = None) -> Path:
    """PNG of one sample of a :class:`~refdem.experiments.RotatingDrum` run (default: the last)
    in side view (x–z): every particle, the measured slice's highest point per bin, the binned
    interval and the fitted line with its angle.  ``obs`` must hold its result."""
    from refdem.experiments.rotating_drum import DRUM_DIAMETER

    plt = _pyplot()
    ex = experiment
    t, samples, k, frame = _drum_sample(ex, obs, which)
    s = samples[k]
    x, r = frame["x"], frame["radius"]
    R = 0.5 * DRUM_DIAMETER
    fig, ax = plt.subplots(figsize=(5.2, 5.2))
    phi = np.linspace(0, 2 * np.pi, 200)
    ax.plot(1e3 * R * np.cos(phi), 1e3 * R * np.sin(phi), "k-", lw=2)
    sl = np.abs(x[:, 1]) < 0.5 * 0.04 - ex.d
    for sel, colour, label in ((~sl, "0.8", "particles near the end walls"),
                               (sl, "0.45", "measured slice |y| < 0.02 − d")):
        ax.scatter(1e3 * x[sel, 0], 1e3 * x[sel, 2], s=(1.4e3 * 2 * r[sel]) ** 2 * 0.7,  # ≈ 1.4 pt per mm on this figure
                   c=colour, label=label, linewidths=0)
    if math.isfinite(s.slope):
        ax.plot(1e3 * s.bin_x, 1e3 * s.bin_top, "b.", ms=6, label="highest z + r per bin")
        xx = np.array([s.x_lo, s.x_hi])
        ax.plot(1e3 * xx, 1e3 * (s.intercept + s.slope * xx), "r-", lw=2,
                label=f"fit: {s.angle_deg:.1f}°")
        for xv in xx:
            ax.axvline(1e3 * xv, color="r", lw=0.6, ls=":")
    ax.set_xlim(-1e3 * R * 1.05, 1e3 * R * 1.05)
    ax.set_ylim(-1e3 * R * 1.05, 1e3 * R * 1.05)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"rotating drum, d = {1e3 * ex.d:g} mm, {ex.rpm:g} rpm, t = {t[k]:.2f} s\n"
                 f"mean {obs['dynamic_angle_deg']:.1f} ± {obs['dynamic_angle_std_deg']:.1f}° over "
                 f"{obs['n_samples']} samples ({obs.info['backend']}, seed {obs.info['seed']})", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_drum_angle(experiment, obs, path: str | Path) -> Path:
    """PNG of a :class:`~refdem.experiments.RotatingDrum` run's sampled angle atan(|slope|)
    against time over the measured revolution, with the mean and ± one standard deviation."""
    plt = _pyplot()
    t, samples = experiment.samples(_result(obs))
    ang = np.array([s.angle_deg for s in samples])
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(t, ang, "o-", ms=3, lw=0.8, label="sample")
    m, sd = obs["dynamic_angle_deg"], obs["dynamic_angle_std_deg"]
    if math.isfinite(m):
        ax.axhline(m, color="r", label=f"mean {m:.1f}°")
        if math.isfinite(sd):
            ax.axhspan(m - sd, m + sd, color="r", alpha=0.15, label=f"± {sd:.1f}° (1 s.d.)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("dynamic angle (deg)")
    ax.legend(fontsize=7)
    ax.set_title(f"rotating drum, d = {1e3 * experiment.d:g} mm, {experiment.rpm:g} rpm "
                 f"({obs.info['backend']}, seed {obs.info['seed']})", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_lifted_cylinder(experiment, obs, path: str | Path) -> Path:
    """PNG of a :class:`~refdem.experiments.LiftedCylinder` heap in side view (all azimuths
    folded onto ρ ≥ 0): the particle centres (the heap's and those left in the lifted
    cylinder), the fitted top points and line (``angle_fit_deg``), the height line from the apex
    to the 95 % spread radius (``angle_height_deg``) and the cylinder where it was held.
    ``obs`` must hold its result."""
    plt = _pyplot()
    ex = experiment
    res = _result(obs)
    from refdem.experiments.lifted_cylinder import heap_mask

    x, rad = res.final["x"], res.final["radius"]
    m = ex.measure(res)
    rho = np.hypot(x[:, 0], x[:, 1])
    Rdisc = 0.5 * ex.DISC_DIAMETER
    heap = heap_mask(x, rad, Rdisc, ex.lifted_edge_height)
    k = 1e3
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.scatter(k * rho[heap], k * x[heap, 2], s=3, c="0.55", label="heap particle centres")
    if (~heap).any():
        ax.scatter(k * rho[~heap], k * x[~heap, 2], s=3, c="orange", label="not on the disc")
    ax.plot(k * m.fit_r, k * m.fit_z, "b.", ms=5, label=f"highest top per bin ({m.fit_bins} bins)")
    if math.isfinite(m.angle_fit_deg):
        rr = np.array([0.0, m.spread_radius])
        ax.plot(k * rr, k * (m.fit_intercept - rr * math.tan(math.radians(m.angle_fit_deg))), "b-",
                label=f"line fit: {m.angle_fit_deg:.1f}°")
    if math.isfinite(m.angle_height_deg):
        ax.plot([0, k * m.spread_radius], [k * m.heap_height, 0], "r--",
                label=f"height / 95 % radius: {m.angle_height_deg:.1f}°")
        ax.axvline(k * m.spread_radius, color="r", lw=0.6, ls=":")
    zc = ex.edge_height(res)
    Rc = 0.5 * ex.Dc
    # the lower part of the cylinder where it is held (its full height would dwarf the heap)
    z_show = zc + min(ex.cylinder_height, 0.3 * ex.Dc)
    ax.plot([k * Rc, k * Rc], [k * zc, k * z_show], "k-", lw=2, label="cylinder (held), lower part")
    ax.plot([0, k * Rdisc], [0, 0], "k-", lw=3)
    ax.set_xlim(0, k * (Rdisc + 2 * ex.d))
    ax.set_ylim(-2, k * z_show * 1.05)
    ax.set_xlabel("distance from the axis (mm)")
    ax.set_ylabel("height above the disc (mm)")
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"lifted cylinder, Dc = {k * ex.Dc:g} mm, d = {k * ex.d:.3g} mm, {m.particles} on the disc "
                 f"({obs.info.get('backend', '?')}, seed {obs.info.get('seed', '?')})", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
