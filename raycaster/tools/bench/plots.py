"""PNG plots of the curves the sections gather (matplotlib, headless)."""
from __future__ import annotations

import os

import numpy as np


def write_plots(plots: dict, folder: str) -> list[str]:
    """PNG plots of the curves gathered by the sections (matplotlib, headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []

    def save(fig, name):
        from ...images import write_file  # whole or not at all: an old file stays intact on failure

        path = os.path.join(folder, name)
        fig.tight_layout()
        write_file(path, lambda fh: fig.savefig(fh, format="png", dpi=110))
        plt.close(fig)
        written.append(path)

    if "convergence" in plots:
        fig, ax = plt.subplots(figsize=(6, 4))
        for name, curve in plots["convergence"].items():
            ms, rmse, _ = zip(*curve, strict=True)
            ax.plot(ms, np.maximum(rmse, 1e-3), marker="o", label=name)
        ax.set(xlabel="elapsed ms", ylabel="RMSE against finished image (8-bit, floor 1e-3)", yscale="log",
               title="progressive convergence")
        ax.legend()
        save(fig, "convergence.png")
    if "analytic" in plots:
        fig, ax = plt.subplots(figsize=(6, 4))
        for name, curve in plots["analytic"].items():
            _, ms, err = zip(*curve[1:], strict=True)
            ax.plot(err, ms, marker="o", label=f"{name} meshes")
            ax.axhline(curve[0][1], ls="--", lw=1, color=ax.lines[-1].get_color(), label=f"{name} analytic")
        ax.set(xlabel="median depth error (radii)", ylabel="ms per image", xscale="log",
               title="analytic against tessellated")
        ax.legend(fontsize=8)
        save(fig, "analytic_vs_mesh.png")
    if "aa" in plots:
        fig, ax = plt.subplots(figsize=(6, 4))
        spp, ms, rmse = zip(*plots["aa"], strict=True)
        ax.plot(spp, rmse, marker="o")
        ax.set(xlabel="samples per pixel", ylabel="RMSE against reference (8-bit)", xscale="log", yscale="log",
               title="anti-aliasing")
        save(fig, "antialiasing.png")
    if "scaling" in plots:
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
        panels = (("meshes", "triangles"), ("images", "pixels"), ("spheres", "spheres"))
        for ax, (key, xl) in zip(axes, panels, strict=True):
            if plots["scaling"][key]:
                x, ms = zip(*plots["scaling"][key], strict=True)
                ax.plot(x, ms, marker="o")
            ax.set(xlabel=xl, ylabel="ms per image", xscale="log", yscale="log", title=f"scaling: {key}")
        save(fig, "scaling.png")
    return written
