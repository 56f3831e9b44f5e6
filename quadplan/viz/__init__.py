"""Figures and animations built from result objects (matplotlib). Nothing else in quadplan imports viz."""

from .animation import animate_flight
from .figures import (
    plot_profiles,
    plot_top_down,
    plot_tracking,
    plot_trajectory,
    plot_world_tree_path,
    save_run_figures,
)

__all__ = ["animate_flight", "plot_profiles", "plot_top_down", "plot_tracking", "plot_trajectory",
           "plot_world_tree_path", "save_run_figures"]
