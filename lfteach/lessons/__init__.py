"""The computations behind the course's figures and widgets, one module per notebook.

A widget in a notebook re-runs a function from here when a slider is released
(:func:`lfteach.widgets.interactive_figure`); the static figure before it calls
the same function with the default values. Keeping these functions in the
library, not in notebook cells, means they are tested like everything else and
a later notebook can reuse them. They are pure numpy (no plotting): each takes
the slider values and a seed, and returns the arrays a figure draws.
"""
