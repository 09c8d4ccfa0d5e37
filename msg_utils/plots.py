"""The one matplotlib set-up of every figure the project draws."""
from __future__ import annotations


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend: nothing here opens a window,
    and a machine without a display must draw the same figures."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt
