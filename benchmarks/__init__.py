"""The encircle benchmark suite, runnable from the repository root as ``python -m benchmarks``.

The suite is :mod:`benchmarks.suite`, outside the installed package; ``encircle bench``
runs it from a clone.
"""
