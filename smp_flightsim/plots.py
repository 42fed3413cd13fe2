"""The static reports' figures and page pieces (`launch.py report`'s perception report,
`launch.py identify --report`'s fits): a `Figure` of panels over one x axis, drawn to PNG with
matplotlib (Agg), and the HTML table and inlined image of a page with no server and no script."""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smp_flightsim.files import write_atomic

MAX_POINTS = 6000  # per plotted series (every k-th sample); the figures of merit use every sample


def plot_stride(n: int) -> int:
    """Every how many of n samples a plotted series keeps (at most about `MAX_POINTS`)."""
    return max(1, n // MAX_POINTS)


@dataclass(frozen=True)
class Figure:
    """A figure: panels of (title, y label, [(label, y values)]) over one x axis (`x_label`, by
    default the time in s), on log-log axes when `loglog`."""

    name: str
    title: str
    time_s: np.ndarray
    panels: tuple[tuple[str, str, tuple[tuple[str, np.ndarray], ...]], ...]
    x_label: str = "time (s)"
    loglog: bool = False


def render_png(fig: Figure, path: Path | None = None) -> bytes:
    """The figure as PNG bytes (matplotlib, Agg), also written to path when given."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure as MplFigure

    mpl = MplFigure(figsize=(9.0, 2.2 * len(fig.panels) + 0.6), dpi=100, layout="constrained")
    axes = mpl.subplots(len(fig.panels), 1, sharex=True, squeeze=False)[:, 0]
    stride = plot_stride(len(fig.time_s))
    for ax, (title, ylabel, lines) in zip(axes, fig.panels):
        for label, y in lines:
            ax.plot(fig.time_s[::stride], y[::stride], label=label, lw=1.0 if label != "error" else 0.8, ls="-" if label != "error" else ":")
        if fig.loglog:
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_title(title, loc="left", fontsize=10)
        ax.set_ylabel(ylabel, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel(fig.x_label)
    mpl.suptitle(fig.title, fontsize=11)
    buf = io.BytesIO()
    mpl.savefig(buf, format="png")
    data = buf.getvalue()
    if path is not None:
        write_atomic(path, data)
    return data


def html_table(rows: list[list[str]]) -> str:
    """rows[0] the header, the others the cells (escaped)."""
    e = html.escape
    return ("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in rows[0]) + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{e(v)}</td>" for v in r) + "</tr>" for r in rows[1:]) + "</table>")  # fmt: skip


def html_image(fig: Figure, png: bytes) -> str:
    """The figure's heading and its PNG inlined."""
    e = html.escape
    return f"<h2>{e(fig.title)}</h2><img alt='{e(fig.title)}' src='data:image/png;base64,{base64.b64encode(png).decode('ascii')}'>"
