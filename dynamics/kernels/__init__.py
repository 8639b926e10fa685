"""The compiled closed loop's kernels, in plain Python compiled by :func:`dynamics.compiled.prepare`
(numba): curves, terms, lanes and blocks."""
