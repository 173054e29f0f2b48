"""Matplotlib rendering of ``QuavWind-v0`` (imported lazily: only when a render mode is used)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt


class Renderer:
    """3-D view of the flown path, the reference over the episode, the vehicle's arms and a wind arrow.

    Args:
        mode: ``"rgb_array"`` (off-screen Agg canvas, returns an (H, W, 3) uint8 frame) or ``"human"``
            (interactive window, refreshed each call).
    """

    def __init__(self, mode: str, size_px: tuple[int, int] = (480, 480)) -> None:
        import matplotlib

        if mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=(size_px[0] / 80, size_px[1] / 80), dpi=80)
            FigureCanvasAgg(self.fig)
        else:
            import matplotlib.pyplot as plt

            if matplotlib.get_backend().lower() == "agg":
                plt.switch_backend("agg")
            plt.ion()
            self.fig = plt.figure(figsize=(size_px[0] / 80, size_px[1] / 80), dpi=80)
        self.mode = mode
        self.ax = self.fig.add_subplot(projection="3d")
        self._ref_path: npt.NDArray[np.float64] | None = None

    def draw(self, engine: Any, row: int, trail: Any) -> npt.NDArray[np.uint8] | None:
        """Redraw vehicle ``row`` of a :class:`~quav_gym.engine.Engine` with its flown ``trail`` (M, 3) [m]."""
        from quav_gym.rotation import quat_to_rotmat

        traj = engine.scenario.reference
        if self._ref_path is None:
            ts = np.linspace(0.0, engine.config.episode_s, 200)
            self._ref_path = np.array([traj.position(float(t)) for t in ts])
        ax = self.ax
        ax.cla()
        ref = self._ref_path
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=0.8, label="reference")
        trail = np.asarray(trail)
        ax.plot(trail[:, 0], trail[:, 1], trail[:, 2], "C0", lw=1.2, label="flown")
        pos = engine.x[row, 0:3]
        rot = quat_to_rotmat(engine.x[row, 6:10])
        arm = 0.25 * 2.0  # drawn twice the real arm length so it is visible at the plot's scale
        for axis, colour in ((0, "C3"), (1, "C2")):
            d = rot[:, axis] * arm
            ax.plot(*[[pos[i] - d[i], pos[i] + d[i]] for i in range(3)], color=colour, lw=2)
        w = engine.wind[row]
        ax.quiver(pos[0], pos[1], pos[2] + 1.0, w[0] * 0.2, w[1] * 0.2, w[2] * 0.2, color="C1", label="wind x0.2 s")
        lo = np.minimum(ref.min(axis=0), trail.min(axis=0)) - 0.5
        hi = np.maximum(ref.max(axis=0), trail.max(axis=0)) + 0.5
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"{engine.scenario.name}  t = {engine.t[row]:5.2f} s  |wind| = {np.linalg.norm(w):4.1f} m/s")
        ax.legend(loc="upper left", fontsize=7)
        self.fig.canvas.draw()
        if self.mode == "rgb_array":
            buf = np.asarray(self.fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
            return buf[..., :3].copy()
        import matplotlib.pyplot as plt

        plt.pause(0.001)
        return None

    def close(self) -> None:
        """Release the figure."""
        if self.mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self.fig)
