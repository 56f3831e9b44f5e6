"""Figures and animations built from result objects (matplotlib). Nothing else in quadplan imports viz."""

import lazy_loader

# names resolve on first use (PEP 562), so importing the package costs nothing until a stage runs
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    'animation': ['animate_flight'],
    'figures': ['plot_profiles', 'plot_top_down', 'plot_tracking', 'plot_trajectory', 'plot_world_tree_path',
                'save_run_figures'],
})
