"""Pictures of an episode: the road and its vehicles, coloured as in the paper's Fig. 4.

RL vehicles are red, the human vehicles an RL vehicle observes (the leader or follower of a
controlled RL vehicle) blue, other humans light grey with a dark edge. Merge's RL vehicles
beyond the N controlled ones drive as humans; they are drawn a paler red so that the FIFO
agent assignment can be seen.

Speed matters more than finesse here: one figure is built per episode and each frame only
replaces the vertices and colours of a single PolyCollection, so a 750-frame GIF takes
seconds, not minutes. matplotlib is imported on first use, never by `import svmix`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .scenarios.base import spec_of

# Vehicle classes, as returned by vehicle_classes().
ABSENT, HUMAN, OBSERVED, RL, RL_UNCONTROLLED = 0, 1, 2, 3, 4
CLASS_NAMES = {HUMAN: "human", OBSERVED: "human observed by RL", RL: "RL",
               RL_UNCONTROLLED: "RL driving as human"}
# RGBA per class (index = class code).
COLORS = np.array([
    [0.0, 0.0, 0.0, 0.0],        # absent: invisible
    [0.86, 0.86, 0.86, 1.0],     # human: light grey
    [0.12, 0.35, 0.85, 1.0],     # observed human: blue
    [0.85, 0.10, 0.10, 1.0],     # RL: red
    [0.98, 0.62, 0.58, 1.0],     # RL beyond the N agent slots: pale red
])
EDGE = (0.15, 0.15, 0.15, 1.0)
ROAD_COLOR = "#9a9a9a"

SUFFIXES = (".gif", ".png")


def vehicle_classes(kernel: Any) -> np.ndarray:
    """Class code of every vehicle slot, (B, M) int8 (see ABSENT ... RL_UNCONTROLLED).

    Reads kernel.alive, is_rl, leader, follower (B, M) and agent_vehicle (B, N). "Observed"
    means the leader or follower of an RL vehicle that an agent controls, as those are the
    neighbours in o_i; RL vehicles are never downgraded to observed.
    """
    alive = np.asarray(kernel.alive, bool)
    is_rl = np.asarray(kernel.is_rl, bool)
    leader = np.asarray(kernel.leader)
    follower = np.asarray(kernel.follower)
    agent_vehicle = np.asarray(kernel.agent_vehicle)
    B, M = alive.shape
    controlled = np.zeros((B, M), bool)
    b, j = np.nonzero(agent_vehicle >= 0)
    controlled[b, agent_vehicle[b, j]] = True
    observed = np.zeros((B, M), bool)
    for nb in (leader, follower):
        # Mark the neighbour slot of every controlled vehicle that has one.
        bb, ii = np.nonzero(controlled & (nb >= 0))
        observed[bb, nb[bb, ii]] = True
    cls = np.full((B, M), HUMAN, np.int8)
    cls[observed] = OBSERVED
    cls[is_rl] = RL_UNCONTROLLED
    cls[controlled] = RL
    cls[~alive] = ABSENT
    return cls


def vehicle_poses(kernel: Any, env: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Centre (M, 2) and unit heading (M, 2) of each slot of one env, from the road geometry.

    The kernel stores front-bumper positions; the body centre sits half a length behind, which
    on the figure-eight rings must be taken along the arc, not along a straight line. Where
    a position lies is the family's (ScenarioSpec.render_track).
    """
    half = 0.5 * kernel.scenario.vehicle_length_m
    track = spec_of(kernel.scenario).render_track(kernel, env)
    x = np.asarray(kernel.x[env], float)
    eps = 0.25
    c = track(x - half)
    d = track(x - half + eps) - track(x - half - eps)
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    return c, d


def _rectangles(centre: np.ndarray, heading: np.ndarray, length: float,
                width: float) -> np.ndarray:
    """(M, 4, 2) corners of oriented rectangles."""
    h = heading * (0.5 * length)
    n = np.stack([-heading[:, 1], heading[:, 0]], axis=-1) * (0.5 * width)
    return np.stack([centre + h + n, centre - h + n, centre - h - n, centre + h - n], axis=1)


class Renderer:
    """Draws one env of a kernel. Build once, then `frame()` per step returns RGB pixels."""

    def __init__(self, kernel: Any, env: int = 0, dpi: int = 80):
        # Figure + the Agg canvas directly, not pyplot: no global backend switch, no window.
        import matplotlib.patches
        from matplotlib.collections import PolyCollection
        from matplotlib.figure import Figure
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.patches import Patch

        self.env = env
        sc = kernel.scenario
        geo = spec_of(sc).render_geometry(kernel)  # the family's picture of its road
        self.veh_len = sc.vehicle_length_m
        self.veh_width = geo.vehicle_width_m
        xlim, ylim, size = geo.xlim, geo.ylim, geo.figsize
        fig = Figure(figsize=size, dpi=dpi)
        self.canvas = FigureCanvasAgg(fig)
        # Readout on top, legend at the bottom, road in between.
        ax = fig.add_axes(list(geo.axes))
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal")
        ax.axis("off")
        # Lane width in points, so the road is drawn to scale.
        pts_per_m = ax.get_position().width * size[0] * 72.0 / (xlim[1] - xlim[0])
        road_lw = max(sc.lane_width_m * pts_per_m, 2.0)
        for pts in geo.roads:
            ax.plot(pts[:, 0], pts[:, 1], color=ROAD_COLOR, lw=road_lw, solid_capstyle="butt",
                    solid_joinstyle="round", zorder=1)
        for pts, color, lw, ls in geo.marks:
            ax.plot(pts[:, 0], pts[:, 1], color=color, lw=lw, ls=ls, zorder=2)
        for (x0, y0, w, h), color in geo.zones:
            ax.add_patch(matplotlib.patches.Rectangle((x0, y0), w, h, facecolor=color,
                                                      edgecolor="none", zorder=2))
        self.cars = PolyCollection([], edgecolors=[EDGE], linewidths=0.7, zorder=3)
        ax.add_collection(self.cars)
        self.text = fig.text(0.02, 0.985, "", ha="left", va="top", family="monospace",
                             fontsize=9)
        handles = [Patch(facecolor=COLORS[c], edgecolor=EDGE, label=CLASS_NAMES[c])
                   for c in (RL, OBSERVED, HUMAN) + ((RL_UNCONTROLLED,) if geo.uncontrolled_rl else ())]
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8,
                   frameon=False, handlelength=1.5, columnspacing=1.2)
        self.fig = fig

    def frame(self, kernel: Any, t_s: float, mean_speed: float, step: int) -> np.ndarray:
        """Draw the current state; returns (H, W, 3) uint8."""
        e = self.env
        cls = vehicle_classes(kernel)[e]
        shown = cls != ABSENT
        centre, heading = vehicle_poses(kernel, e)
        verts = _rectangles(centre[shown], heading[shown], self.veh_len, self.veh_width)
        self.cars.set_verts(list(verts))
        self.cars.set_facecolors(COLORS[cls[shown]])
        n_rl = int(np.sum(cls == RL))
        self.text.set_text(f"t = {t_s:6.1f} s  step {step:4d}  mean speed {mean_speed:5.2f} m/s\n"
                           f"vehicles {int(shown.sum()):3d}, RL agents {n_rl}")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def check_out(out: str | Path) -> Path:
    """The output file's checks, before any simulation: a known extension, a folder that
    exists and is one."""
    out = Path(out)
    if out.suffix.lower() not in SUFFIXES:
        raise ValueError(f"--out {str(out)!r}: unknown extension {out.suffix or '(none)'!r}, "
                         "must be .gif (animation) or .png (still)")
    if out.is_dir():
        raise IsADirectoryError(f"--out {out}: is a folder, give a file name ending .gif/.png")
    parent = out.parent
    if parent.exists() and not parent.is_dir():
        raise NotADirectoryError(f"--out {out}: {parent} is a file, not a folder")
    if not parent.exists():
        raise FileNotFoundError(f"--out {out}: folder {str(parent)!r} does not exist")
    return out


def write_frames(frames: list[np.ndarray], out: Path, fps: int) -> None:
    """Write RGB frames to `out`: a PNG of the last frame, or a GIF of all of them."""
    from PIL import Image

    if out.suffix.lower() == ".png":
        Image.fromarray(frames[-1]).save(out)
        return
    # One shared palette keeps colours stable from frame to frame. It is built from the
    # first frame plus a swatch of every class colour, since the first frame may not yet
    # show every class (merge starts nearly empty).
    swatch = np.repeat((COLORS[1:, :3] * 255).astype(np.uint8)[:, None, :],
                       frames[0].shape[1], axis=1)
    swatch = np.repeat(swatch, 8, axis=0)
    pal = Image.fromarray(np.concatenate([frames[0], swatch])).quantize(
        colors=64, method=Image.Quantize.MEDIANCUT)
    imgs = [Image.fromarray(f).quantize(palette=pal, dither=Image.Dither.NONE)
            for f in frames]
    imgs[0].save(out, save_all=True, append_images=imgs[1:],
                 duration=int(round(1000 / fps)), loop=0, optimize=False)
