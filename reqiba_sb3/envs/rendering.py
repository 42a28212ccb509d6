"""Top-view rendering of a scenario: buildings shaded by height, BSs, candidates, UAV path,
serving link and the illuminated ring sector (a shapely polygon). Units: metres."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import shapely
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from reqiba_sb3.envs.channel import elevation_rad, ring_radii
from reqiba_sb3.envs.scenario import Scenario

_RASTER_PX = 600


def sector_polygon(
    uav_xy: NDArray[np.float64],
    bearing_rad: float,
    inner_m: float,
    outer_m: float,
    beamwidth_rad: float,
    clip_m: float,
) -> BaseGeometry:
    """The ring sector ``inner <= r <= outer``, ``|angle - bearing| <= beamwidth/2`` around the UAV,
    clipped to the square ``[-clip_m, clip_m]^2`` (an infinite outer radius is clipped too): a polygon, or a
    collection of them where the clip cuts it, or empty."""
    centre = shapely.Point(*uav_xy)
    reach = 4.0 * clip_m + float(np.hypot(*uav_xy))
    outer = min(outer_m, reach)
    ring: BaseGeometry = centre.buffer(outer, quad_segs=32)
    if inner_m > 0:
        ring = ring.difference(centre.buffer(inner_m, quad_segs=32))
    angles = bearing_rad + np.linspace(-beamwidth_rad / 2, beamwidth_rad / 2, 33)
    wedge = shapely.Polygon(
        np.vstack([uav_xy, uav_xy + 2 * reach * np.stack([np.cos(angles), np.sin(angles)], axis=1)])
    )
    return ring.intersection(wedge).intersection(shapely.box(-clip_m, -clip_m, clip_m, clip_m))


def _height_raster(scenario: Scenario, px: int) -> NDArray[np.float64]:
    """Building height at each pixel of the area (NaN on the streets), shape (px, px), row = y."""
    grid = scenario.grid
    half = scenario.config.area_m / 2.0
    coords = -half + (np.arange(px) + 0.5) * (2 * half / px)
    cell = np.floor((coords - grid.origin_m) / grid.pitch_m).astype(int)
    off = coords - (grid.origin_m + cell * grid.pitch_m + grid.gap_m)
    inside = (cell >= 0) & (cell < grid.n) & (off > 0) & (off < grid.width_m)
    c = np.clip(cell, 0, grid.n - 1)
    h = grid.heights_m[c[None, :], c[:, None]]  # [row=y, col=x] -> heights[i=x, j=y]
    return np.where(inside[None, :] & inside[:, None], h, np.nan)


class ScenarioRenderer:
    """Draws frames of an episode on a persistent matplotlib figure.

    :param human: show the figure in a window (pyplot) instead of drawing off-screen only.
    """

    def __init__(self, human: bool = False) -> None:
        self.human = human
        if human:
            # Imported where used: pyplot picks a GUI backend, which only the "human" render mode wants.
            import matplotlib.pyplot as plt

            self._fig = plt.figure(figsize=(6, 6), dpi=100)
            plt.ion()
        else:
            self._fig = Figure(figsize=(6, 6), dpi=100)
            FigureCanvasAgg(self._fig)
        self._ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
        self._scenario_id: int | None = None
        self._dynamic: list[Any] = []
        self._background: Any = None

    def _canvas(self) -> FigureCanvasAgg:
        """The figure's canvas: Agg's off-screen one, or the window's (pyplot's interactive backends draw with
        Agg too: blitting and ``buffer_rgba``)."""
        return cast("FigureCanvasAgg", self._fig.canvas)

    def _draw_static(self, sc: Scenario) -> None:
        ax = self._ax
        ax.clear()
        half = sc.config.area_m / 2.0
        raster = _height_raster(sc, _RASTER_PX)
        ax.set_facecolor("white")
        ax.imshow(
            raster,
            origin="lower",
            extent=(-half, half, -half, half),
            cmap="Greys",
            vmin=0.0,
            vmax=max(1.0, float(np.nanmax(raster)) if np.isfinite(raster).any() else 1.0),
            interpolation="nearest",
        )
        ax.scatter(sc.bs_xy[:, 0], sc.bs_xy[:, 1], s=12, c="tab:blue", marker="^", zorder=3)
        ax.plot(sc.trajectory[:, 0], sc.trajectory[:, 1], color="tab:orange", lw=1.0, ls="--", zorder=3)
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
        ax.set_axis_off()
        canvas = self._canvas()
        canvas.draw()
        self._background = canvas.copy_from_bbox(self._fig.bbox)
        self._scenario_id = id(sc)

    def draw(self, sc: Scenario, t: int, serving: int) -> NDArray[np.uint8]:
        """Draw step ``t`` (current association ``serving``) and return the RGB frame (H, W, 3)."""
        if self._scenario_id != id(sc):
            self._draw_static(sc)
        for artist in self._dynamic:
            artist.remove()
        self._dynamic = []
        ax = self._ax
        cfg = sc.config
        uav = sc.trajectory[t]
        cand = sc.candidates(t)
        self._dynamic.append(
            ax.scatter(
                sc.bs_xy[cand, 0], sc.bs_xy[cand, 1], s=60, facecolors="none", edgecolors="tab:green", lw=1.5, zorder=4
            )
        )
        if serving >= 0:
            r = float(sc.horizontal_m[t, serving])
            u, v = ring_radii(elevation_rad(r, cfg.height_difference_m), cfg.height_difference_m, cfg.beamwidth_rad)
            poly = sector_polygon(
                uav, float(sc.bearing_rad[t, serving]), float(u), float(v), cfg.beamwidth_rad, cfg.area_m / 2.0
            )
            for part in getattr(poly, "geoms", [poly]):
                if not part.is_empty and part.geom_type == "Polygon":
                    xs, ys = part.exterior.xy
                    self._dynamic.extend(ax.fill(xs, ys, color="tab:cyan", alpha=0.3, lw=0, zorder=2))
            interferers = sc.illuminated(t, serving)
            self._dynamic.append(
                ax.scatter(sc.bs_xy[interferers, 0], sc.bs_xy[interferers, 1], s=16, c="tab:red", marker="^", zorder=4)
            )
            self._dynamic.extend(
                ax.plot(
                    [uav[0], sc.bs_xy[serving, 0]], [uav[1], sc.bs_xy[serving, 1]], color="tab:green", lw=2.0, zorder=5
                )
            )
        self._dynamic.extend(
            ax.plot(sc.trajectory[: t + 1, 0], sc.trajectory[: t + 1, 1], color="tab:orange", lw=2.0, zorder=5)
        )
        self._dynamic.append(ax.scatter([uav[0]], [uav[1]], s=50, c="black", marker="o", zorder=6))
        # Blit: restore the cached static layer and draw only this step's artists on top.
        canvas = self._canvas()
        canvas.restore_region(self._background)
        for artist in sorted(self._dynamic, key=lambda a: a.get_zorder()):
            ax.draw_artist(artist)
        if self.human:
            canvas.blit(self._fig.bbox)
        frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        if self.human:
            import matplotlib.pyplot as plt

            plt.pause(0.001)
        return frame

    def close(self) -> None:
        if self.human:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
