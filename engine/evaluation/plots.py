"""PNG figures with matplotlib's Agg backend (no Qt, no display)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402
from matplotlib.path import Path  # noqa: E402
import numpy as np  # noqa: E402

from ..graph.citygraph import CityGraph  # noqa: E402
from .codec_eval import DecodedBuilding  # noqa: E402


def _path(polygon) -> Path:
    """A matplotlib path of a polygon with its holes."""
    rings = [np.asarray(polygon.exterior.coords)[:, :2]] + [np.asarray(r.coords)[:, :2] for r in polygon.interiors]
    codes = []
    for ring in rings:
        codes.extend([Path.MOVETO] + [Path.LINETO] * (len(ring) - 2) + [Path.CLOSEPOLY])
    return Path(np.concatenate(rings), codes)


def _patches(polygons: Sequence, **style) -> PatchCollection:
    return PatchCollection([PathPatch(_path(p)) for p in polygons], **style)


def plot_round_trip(graph: CityGraph, decoded: List[DecodedBuilding], path: str, max_blocks: int = 60) -> None:
    """Real buildings (grey) against decoded ones (red outlines) on the blocks nearest the city centre."""
    occupied = np.flatnonzero(graph.n_buildings_per_block > 0)
    centre = graph.centroids[occupied].mean(axis=0) if len(occupied) else np.zeros(2)
    near = occupied[np.argsort(np.hypot(*(graph.centroids[occupied] - centre).T))[:max_blocks]]
    chosen = set(near.tolist())
    fig, ax = plt.subplots(figsize=(10, 10), dpi=110)
    ax.add_collection(_patches([graph.blocks[b] for b in near], facecolor="#f4f1ea", edgecolor="#999999", lw=0.6))
    real = [graph.buildings[i] for i in np.flatnonzero(np.isin(graph.building_block, near))]
    ax.add_collection(_patches(real, facecolor="#9a9a9a", edgecolor="none"))
    ax.add_collection(_patches([d.footprint for d in decoded if d.block in chosen],
                               facecolor="none", edgecolor="#d62728", lw=0.7))
    if len(near):
        bounds = np.array([graph.blocks[b].bounds for b in near])
        ax.set_xlim(bounds[:, 0].min(), bounds[:, 2].max())
        ax.set_ylim(bounds[:, 1].min(), bounds[:, 3].max())
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title(f"{graph.name}: real buildings (grey) and their codec round trip (red)\n"
                 f"© OpenStreetMap contributors", fontsize=10)
    fig.savefig(path, format="png", bbox_inches="tight")
    plt.close(fig)


@dataclass
class Panel:
    """One map of a figure: footprints with heights and their source ("prior" grey, others by height)."""

    title: str
    footprints: Sequence
    heights: Sequence[float]
    sources: Sequence[str]


def central_blocks(graph: CityGraph, max_blocks: int = 60) -> np.ndarray:
    centre = graph.centroids.mean(axis=0)
    return np.argsort(np.hypot(*(graph.centroids - centre).T))[:max_blocks]


def real_panel(graph: CityGraph, title: str = "real") -> Panel:
    """The city's real buildings, coloured by height like generated ones."""
    return Panel(title, graph.buildings, graph.heights, ["real"] * len(graph.buildings))


def plot_panels(graph: CityGraph, panels: Sequence[Panel], path, title: str, max_blocks: int = 60,
                counts: bool = False) -> None:
    """Maps of the same central blocks side by side, one colour scale of height; ``counts`` adds a histogram
    of buildings per block of each panel. ``path``: a file name or a binary file object (PNG)."""
    from matplotlib import cm, colors
    near = central_blocks(graph, max_blocks)
    bounds = np.array([graph.blocks[b].bounds for b in near])
    x0, y0, x1, y1 = bounds[:, 0].min(), bounds[:, 1].min(), bounds[:, 2].max(), bounds[:, 3].max()
    coloured = [h for p in panels for h, src in zip(p.heights, p.sources) if src != "prior" and np.isfinite(h)]
    norm = colors.Normalize(vmin=0.0, vmax=max(20.0, float(np.percentile(coloured, 95))) if coloured else 20.0)
    ramp = cm.get_cmap("YlOrRd")
    width = len(panels) + (1 if counts else 0)
    fig, axes = plt.subplots(1, width, figsize=(7 * width, 7.6), dpi=100, squeeze=False)
    for ax, panel in zip(axes[0], panels):
        ax.add_collection(_patches([graph.blocks[b] for b in near], facecolor="#f4f1ea", edgecolor="#999999",
                                   lw=0.6))
        inside = [i for i, f in enumerate(panel.footprints) if x0 <= f.centroid.x <= x1 and y0 <= f.centroid.y <= y1]
        prior = [panel.footprints[i] for i in inside if panel.sources[i] == "prior"]
        other = [i for i in inside if panel.sources[i] != "prior"]
        ax.add_collection(_patches(prior, facecolor="#9a9a9a", edgecolor="none"))
        ax.add_collection(_patches([panel.footprints[i] for i in other], edgecolor="#5a5a5a", lw=0.3, facecolor=[
            ramp(norm(panel.heights[i])) if np.isfinite(panel.heights[i]) else "#c8c8c8" for i in other]))
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(panel.title, fontsize=11)
    if counts:
        ax = axes[0][-1]
        for panel in panels:
            per_block = _buildings_per_block(graph, panel.footprints)
            ax.hist(per_block, bins=30, range=(0, max(10, np.percentile(per_block, 98))), histtype="step", lw=1.5,
                    label=panel.title)
        ax.set_xlabel("buildings per block")
        ax.set_ylabel("blocks")
        ax.legend(fontsize=9)
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap=ramp), ax=list(axes[0][:len(panels)]), shrink=0.6,
                 label="height (m); priors grey")
    fig.suptitle(f"{title}; © OpenStreetMap contributors", fontsize=11)
    fig.savefig(path, format="png", bbox_inches="tight")
    plt.close(fig)


def _buildings_per_block(graph: CityGraph, footprints: Sequence) -> np.ndarray:
    from ..graph.assign import assign_to_faces, building_centroids
    owner = assign_to_faces(graph.blocks, building_centroids(list(footprints))) if len(footprints) else np.zeros(0)
    known = np.flatnonzero(graph.known)
    return np.bincount(owner[owner >= 0].astype(int), minlength=graph.n_blocks)[known]


def plot_layout(graph: CityGraph, footprints: Sequence, heights: Sequence[float], sources: Sequence[str], path: str,
                title: str, max_blocks: int = 60) -> None:
    """Priors (grey) and generated buildings (coloured by height) on the blocks nearest the city centre."""
    plot_panels(graph, [Panel(title, footprints, heights, sources)], path, graph.name, max_blocks)
