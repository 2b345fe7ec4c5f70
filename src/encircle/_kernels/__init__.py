"""Compiled kernels (Numba): imported only through :func:`encircle.kernels.load`.

Each module here imports Numba at the top and defines ``numba.njit(cache=True)``
functions, compiled lazily on first call. Every kernel names the reference code it
replaces, and returns the same bits (see :mod:`encircle.kernels`).
"""
