"""Synthetic meshes for tests and benchmarks.

``bumpy_torus(nu, nv)`` is the irregular torus of the eigensolver benchmark
(``benches/eigen``): a torus whose vertices are unevenly spaced around the axis and
whose tube radius varies, so no two eigenvalues coincide by symmetry.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bumpy_torus"]


def bumpy_torus(nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """The bumpy torus with ``nu`` vertices around the axis and ``nv`` around the tube:
    ``(V, F)``, ``nu * nv`` vertices and ``2 * nu * nv`` outward-wound triangles."""
    tau = 2 * np.pi
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    u = tau * (i + 0.3 * np.sin(tau * i / nu)) / nu
    v = tau * j / nv
    r = 0.4 * (1 + 0.08 * np.sin(3 * u) * np.cos(2 * v))
    rr = 1 + r * np.cos(v)
    V = np.stack([rr * np.cos(u), rr * np.sin(u), r * np.sin(v)], axis=-1).reshape(-1, 3)

    def idx(a, b):
        return (a % nu) * nv + (b % nv)

    a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return V, F
