"""Pareto charts of effect contributions and contour plots of response surfaces.

Drawn on matplotlib's Agg canvas (``matplotlib.figure.Figure``; no display, no global
backend switch).  The Pareto chart follows Design-Expert's: bars of each term's %
contribution in decreasing order with the cumulative % as a line; dummy terms grey.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from refdoe.rsm import ResponseSurface


def pareto_chart(contributions: Mapping[str, pd.Series], path: str | Path,
                 dummies: Sequence[str] = (), title: str = "", ncols: int = 3) -> Path:
    """One panel per entry of ``contributions`` (name -> % contribution by term)."""
    n = len(contributions)
    nrows = int(np.ceil(n / ncols))
    fig = Figure(figsize=(4.2 * ncols, 3.2 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    for i, (name, s) in enumerate(contributions.items()):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        s = s.sort_values(ascending=False)
        colours = ["0.65" if t in dummies else "C0" for t in s.index]
        ax.bar(range(len(s)), s.to_numpy(), color=colours)
        ax.set_xticks(range(len(s)), s.index, fontsize=7, rotation=60)
        ax.set_ylabel("% contribution")
        ax.set_title(name, fontsize=10)
        ax2 = ax.twinx()
        ax2.plot(range(len(s)), np.cumsum(s.to_numpy()), "C3.-", lw=1)
        ax2.set_ylim(0, 105)
        ax2.set_ylabel("cumulative %", fontsize=8)
    if title:
        fig.suptitle(title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def contour_plot(model: ResponseSurface, x_name: str, y_name: str, path: str | Path,
                 fixed: Mapping[str, float] | None = None, actual: bool = True,
                 title: str = "", marks: Mapping[str, Sequence[float]] | None = None,
                 n: int = 81, ax_range: float = 1.0) -> Path:
    """Filled contours of ``model`` over two coded factors (others at ``fixed``, default 0),
    axes in actual units when the model has factors; ``marks`` label points
    (coded (x, y)) on the plot.  Design points of the model are drawn as dots."""
    names = model.names
    ix, iy = names.index(x_name), names.index(y_name)
    g = np.linspace(-ax_range, ax_range, n)
    gx, gy = np.meshgrid(g, g)
    pts = np.zeros((gx.size, len(names)))
    for j, nm in enumerate(names):
        pts[:, j] = (fixed or {}).get(nm, 0.0)
    pts[:, ix], pts[:, iy] = gx.ravel(), gy.ravel()
    z = model.predict(pts).reshape(gx.shape)
    use_actual = actual and model.factors is not None
    fx = model.factors[ix].to_actual if use_actual else (lambda v: v)
    fy = model.factors[iy].to_actual if use_actual else (lambda v: v)
    fig = Figure(figsize=(5.2, 4.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    cs = ax.contourf(fx(gx), fy(gy), z, levels=15, cmap="viridis")
    cl = ax.contour(fx(gx), fy(gy), z, levels=cs.levels[::2], colors="k", linewidths=0.5)
    ax.clabel(cl, fontsize=7, fmt="%.2f")
    fig.colorbar(cs, ax=ax, label=model.response)
    on_plane = np.all(np.delete(model.x, [ix, iy], axis=1) ==
                      np.array([(fixed or {}).get(nm, 0.0) for k, nm in enumerate(names)
                                if k not in (ix, iy)]), axis=1)
    ax.plot(fx(model.x[on_plane, ix]), fy(model.x[on_plane, iy]), "wo", ms=4, mec="k", clip_on=False)
    for label, (mx, my) in (marks or {}).items():
        ax.plot(fx(mx), fy(my), "r*", ms=12, mec="k")
        ax.annotate(label, (fx(mx), fy(my)), textcoords="offset points", xytext=(6, 6),
                    fontsize=8, color="r")
    unit = " (actual)" if use_actual else " (coded)"
    ax.set_xlabel(x_name + unit)
    ax.set_ylabel(y_name + unit)
    if title:
        ax.set_title(title, fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
