"""PNG figures with matplotlib's Agg backend (no Qt, no display)."""

from __future__ import annotations

from typing import List, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402
from matplotlib.path import Path  # noqa: E402
import numpy as np  # noqa: E402

from .citygraph import CityGraph  # noqa: E402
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
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def plot_layout(graph: CityGraph, footprints: Sequence, heights: Sequence[float], sources: Sequence[str], path: str,
                title: str, max_blocks: int = 60) -> None:
    """Priors (grey) and generated buildings (coloured by height) on the blocks nearest the city centre."""
    from matplotlib import cm, colors
    centre = graph.centroids.mean(axis=0)
    near = np.argsort(np.hypot(*(graph.centroids - centre).T))[:max_blocks]
    fig, ax = plt.subplots(figsize=(10, 10), dpi=110)
    ax.add_collection(_patches([graph.blocks[b] for b in near], facecolor="#f4f1ea", edgecolor="#999999", lw=0.6))
    bounds = np.array([graph.blocks[b].bounds for b in near])
    x0, y0, x1, y1 = bounds[:, 0].min(), bounds[:, 1].min(), bounds[:, 2].max(), bounds[:, 3].max()
    inside = [i for i, f in enumerate(footprints) if x0 <= f.centroid.x <= x1 and y0 <= f.centroid.y <= y1]
    prior = [footprints[i] for i in inside if sources[i] == "prior"]
    generated = [i for i in inside if sources[i] == "generated"]
    ax.add_collection(_patches(prior, facecolor="#9a9a9a", edgecolor="none"))
    norm = colors.Normalize(vmin=0.0, vmax=max(20.0, float(np.nanpercentile([heights[i] for i in generated], 95)))
                            if generated else 20.0)
    ramp = cm.get_cmap("YlOrRd")
    ax.add_collection(_patches([footprints[i] for i in generated],
                               facecolor=[ramp(norm(heights[i] if np.isfinite(heights[i]) else 0.0)) for i in generated],
                               edgecolor="#5a5a5a", lw=0.3))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_axis_off()
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap=ramp), ax=ax, shrink=0.6, label="generated height (m)")
    ax.set_title(f"{title}\nprior buildings grey; © OpenStreetMap contributors", fontsize=10)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
