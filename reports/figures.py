"""The figures of a case's section, drawn by kind: a scene's plug-in names the kind and gives the
data (``CaseRecord.figures``: ``{"kind", "data"}``), the page draws it with :data:`FIGURES`.

A kind is a function of its data returning an embedded PNG, with the alternative text the page
gives the image. A scene that needs a figure no kind draws adds its function here under a new
kind; the page itself dispatches on nothing.
"""
from __future__ import annotations

import base64
import io
import json

import matplotlib
import numpy as np

matplotlib.use("Agg")  # pages are drawn without a display
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

from reports.errors import ReportInputError  # noqa: E402


def png(fig) -> str:
    """The figure as an embedded PNG; its legend entries go into the PNG's text (``Legend``, JSON) so
    that a reader of the page (the browser test) can check them."""
    labels = [t.get_text() for ax in fig.axes for leg in ([ax.get_legend()] if ax.get_legend() else [])
              for t in leg.get_texts()]
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight", metadata={"Legend": json.dumps(labels)})
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def in_mm(label: str) -> tuple[str, float]:
    """A length axis in metres is drawn in millimetres (its ticks would crowd otherwise)."""
    return (label.replace("(m)", "(mm)"), 1e3) if label.endswith("(m)") else (label, 1.0)


def profile_figure(profile: dict) -> str:
    fig, ax = plt.subplots(figsize=(5.6, 3.6))
    x_label, sx = in_mm(profile.get("x_label", "x"))
    x = np.asarray(profile["x"], float) * sx
    y = np.asarray(profile["dem"], float)
    err = np.asarray(profile.get("dem_error") or np.zeros_like(y), float)
    ax.fill_between(x, y - err, y + err, color="0.8", label="DEM ± error")
    ax.plot(x, y, "k.", ms=4, label="DEM (coarse-grained)")
    for name, curve in profile.get("continuum", {}).items():
        ax.plot(np.asarray(curve.get("x", profile["x"]), float) * sx, np.asarray(curve["y"], float), label=name)
    ax.set_xlabel(x_label)
    ax.set_ylabel(profile.get("y_label", "value"))
    ax.locator_params(axis="x", nbins=6)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.set_title(profile.get("title", ""), fontsize=9)
    return png(fig)


def streamline_figure(fields: dict) -> str:
    """DEM and continuum stream lines on the same axes (x/W, y/W from the container's corner), coloured
    by the speed on one scale per panel with its colour bar below the panel (the title above stays clear)."""
    panels = [(name, f) for name, f in fields.items() if isinstance(f, dict) and "u" in f]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 5.0), squeeze=False, sharex=True,
                             sharey=True, layout="constrained")
    for ax, (name, f) in zip(axes[0], panels):
        x, y = np.asarray(f["x"], float), np.asarray(f["y"], float)
        u, v = np.asarray(f["u"], float), np.asarray(f["v"], float)
        speed = np.hypot(u, v)
        if np.all(np.isfinite(speed)) and speed.max() > 0:
            sp = ax.streamplot(x, y, u, v, color=speed, cmap="viridis", density=1.0, linewidth=0.9)
            fig.colorbar(sp.lines, ax=ax, location="bottom", shrink=0.85, label=f.get("speed_label", "speed"))
        ax.set_title(name, fontsize=10)
        ax.set_aspect("equal")
        ax.set_xlabel(f.get("x_label", "x"))
    axes[0][0].set_ylabel(panels[0][1].get("y_label", "y") if panels else "y")
    return png(fig)


def width_figure(sweep: dict) -> str:
    """A CG quantity against the CG width (particle diameters, log axis)."""
    fig, ax = plt.subplots(figsize=(4.6, 3.0))
    ax.plot(sweep["widths_d"], sweep["value"], "o-")
    ax.set_xscale("log")
    ax.set_xticks(sweep["widths_d"], [f"{w:g}" for w in sweep["widths_d"]])
    ax.minorticks_off()
    ax.set_xlabel("CG width (particle diameters)")
    ax.set_ylabel(sweep.get("label", "value"))
    return png(fig)


BUDGET_LABELS = {"kinetic": "kinetic", "elastic": "elastic contact", "dashpot_normal": "normal dashpot",
                 "dashpot_tangential": "tangential dashpot", "sliding": "sliding", "boundary": "base / wall",
                 "affine_normal": "normal dashpot, affine", "affine_tangential": "tangential dashpot, affine"}


def budget_figure(budget: dict) -> str:
    """The shear stress profile split into its parts, the total, and what the weight requires (mm, Pa)."""
    prof = budget["profiles"]
    x = np.asarray(prof["x"]) * 1e3
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    ax.plot(x, prof["total"], "k-", lw=2, label="total")
    if prof.get("weight") is not None:
        ax.plot(x, prof["weight"], "k--", lw=1.2, label="required by the weight")
    for key, label in BUDGET_LABELS.items():
        style = ":" if key.startswith("affine") else "-"
        ax.plot(x, prof[key], style, lw=1, label=label)
    ax.set_xlabel(f"{prof.get('x_label', 'z')} (mm)")
    ax.set_ylabel("shear stress, compression positive (Pa)")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return png(fig)




#: kind -> (draw(data) -> embedded PNG, the image's alternative text)
FIGURES = {"profile": (profile_figure, "profile"), "streamlines": (streamline_figure, "streamlines"),
           "width_sweep": (width_figure, "CG width sweep"), "stress_budget": (budget_figure, "stress budget")}


def draw(figure: dict) -> dict:
    """One figure of a record, ``{"kind", "data"}``, as ``{"src", "alt"}``; an unknown kind is an
    error naming the kinds."""
    kind = figure.get("kind")
    if kind not in FIGURES:
        raise ReportInputError(f"figure kind {kind!r}: not drawn by the page; kinds: {', '.join(FIGURES)}")
    fn, alt = FIGURES[kind]
    return {"src": fn(figure["data"]), "alt": alt}
