"""Pictures of a comparison, a diagnosis and an investigation (matplotlib, Agg; PNG files)."""
from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def parity(cmp, path) -> None:
    """Model mean against measured value, ±2σ bars, one colour per test; the 1:1 line."""
    plt = _plt()
    t = cmp.table()
    fig, axes = plt.subplots(1, len(t["unit"].unique()), figsize=(5.5 * len(t["unit"].unique()), 5),
                             squeeze=False)
    for ax, (unit, g) in zip(axes[0], t.groupby("unit")):
        for exp, ge in g.groupby("experiment"):
            ax.errorbar(ge["measured"], ge["model"], xerr=2 * ge["sigma"], fmt="o", capsize=3,
                        label=exp)
        lo = min(g["measured"].min(), g["model"].min())
        hi = max(g["measured"].max(), g["model"].max())
        pad = 0.05 * (hi - lo + 1e-12)
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k--", lw=1)
        ax.set_xlabel(f"measured [{unit}]")
        ax.set_ylabel(f"model mean [{unit}]")
        ax.legend(fontsize=8)
    fig.suptitle(f"parity: {cmp.summary()}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def residuals(cmp, path) -> None:
    """z against every condition column, one row of panels per test."""
    plt = _plt()
    t = cmp.table()
    base_cols = {"experiment", "observable", "unit", "measured", "std", "n", "model",
                 "model_seed_std", "residual", "sigma", "z"}
    exps = sorted(t["experiment"].unique())
    ncond = max(1, max(sum(1 for c in t.columns if c not in base_cols
                           and t.loc[t.experiment == e, c].notna().any()
                           and t.loc[t.experiment == e, c].nunique() > 1) for e in exps))
    fig, axes = plt.subplots(len(exps), ncond, figsize=(4.5 * ncond, 3.2 * len(exps)),
                             squeeze=False)
    for row, e in enumerate(exps):
        g = t[t.experiment == e]
        conds = [c for c in t.columns if c not in base_cols and g[c].notna().any()
                 and g[c].nunique() > 1] or [None]
        for col in range(ncond):
            ax = axes[row][col]
            if col >= len(conds):
                ax.axis("off")
                continue
            c = conds[col]
            for obs, go in g.groupby("observable"):
                x = go[c] if c else np.arange(len(go))
                ax.plot(x, go["z"], "o", label=obs)
            ax.axhline(0, color="k", lw=0.8)
            for s in (-2, 2):
                ax.axhline(s, color="grey", ls=":", lw=0.8)
            ax.set_xlabel(c or "point")
            ax.set_ylabel("z = residual / σ")
            ax.set_title(e, fontsize=9)
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fingerprints(diag, path) -> None:
    """Whitened residual next to each effect's projected fingerprint (scaled by its estimate)."""
    plt = _plt()
    cmp = diag.comparison
    labels = [p.label() for p in cmp.measurements]
    x = np.arange(len(labels))
    fig, ax = plt.subplots(figsize=(max(6, 0.5 * len(labels) + 3), 4.5))
    ax.bar(x, cmp.residual / cmp.sigma, color="lightgrey", label="z (residual / σ)")
    for s in diag.ranked()[:4]:
        proj = np.asarray(s.projected, float)
        if proj.ndim == 2:
            proj = proj[:, 0]
        n = np.linalg.norm(proj)
        if n == 0:
            continue
        zr = cmp.residual / cmp.sigma
        scale = float(proj @ zr) / (n * n)   # the projected fingerprint fitted to z
        ax.plot(x, scale * proj, "o-", ms=4, label=f"{s.effect} ({diag.verdicts[s.effect]})")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=70, ha="right", fontsize=7)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("whitened change")
    ax.legend(fontsize=7)
    ax.set_title("residuals and what each effect (beyond the base parameters) would explain",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def history(inv, path) -> None:
    """χ² and RMS z against the step, overall and per test."""
    plt = _plt()
    h = inv.history()
    he = inv.history_by_experiment()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].plot(h["step"], h["chi2"], "o-k", label="all tests")
    axes[0].plot(h["step"], h["dof"], "--", color="grey", label="dof (χ² expected)")
    for e, g in he.groupby("experiment"):
        axes[0].plot(g["step"], g["chi2"], "s:", label=e)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("χ²")
    axes[1].plot(h["step"], h["rms_z"], "o-k", label="all tests")
    for e, g in he.groupby("experiment"):
        axes[1].plot(g["step"], g["rms_z"], "s:", label=e)
    axes[1].axhline(1, color="grey", ls="--", lw=0.8)
    axes[1].set_ylabel("RMS z")
    for ax in axes:
        ax.set_xticks(h["step"])
        ax.set_xticklabels(h["model"], rotation=20, ha="right", fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def p_value_ecdf(samples: dict, path, title: str = "") -> None:
    """The empirical distribution function of lack-of-fit p-values under the null, one line per
    sample (``samples``: label -> p-values), against the uniform diagonal a calibrated test
    follows, and around it the 95 % Dvoretzky–Kiefer–Wolfowitz band of each sample size
    (Massart 1990: ε = √(ln(2/0.05) / 2n)) that a calibrated test's line stays inside.  A line
    above the band at small p: too many false alarms; below it: a conservative test."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot([0, 1], [0, 1], "k--", lw=1, label="uniform (a calibrated test)")
    sizes = sorted({len(p) for p in samples.values() if len(p)})
    for k, n in enumerate(sizes):
        eps = np.sqrt(np.log(2 / 0.05) / (2 * n))
        style = dict(color="grey", lw=0.8, ls=(0, (1, 1 + 2 * k)))
        ax.plot([0, 1], [eps, 1 + eps], label=f"95 % band, n = {n}", **style)
        ax.plot([0, 1], [-eps, 1 - eps], **style)
    for label, p in samples.items():
        p = np.sort(np.asarray(p, float))
        n = len(p)
        if n == 0:
            continue
        x = np.concatenate([[0.0], p, [1.0]])
        y = np.concatenate([[0.0], np.arange(1, n + 1) / n, [1.0]])
        ax.step(x, y, where="post", label=f"{label} (n = {n})")
    ax.axvline(0.05, color="grey", lw=0.8, ls=":")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("lack-of-fit p-value")
    ax.set_ylabel("fraction of draws with a smaller p")
    ax.legend(fontsize=7, loc="upper left")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
