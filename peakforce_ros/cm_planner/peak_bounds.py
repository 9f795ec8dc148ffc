"""The bound on the CM acceleration, ``|u_k - g| <= M`` at every step, in two forms.

- :class:`ConeBound`: the true circle or sphere, one second-order cone per step.
- :class:`PolygonBound`: the paper's inscribed polygon, 4n equal edges (n per quadrant) with
  vertices on the circle of radius M, one linear row per edge and step; in 3-D an inscribed
  polyhedron with vertices on a latitude/longitude grid (4n longitudes, 2n + 1 latitudes).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.sparse as sp


class ConeBound:
    """``|u_k - g|_2 <= M`` as K second-order cones ``(M, u_k - g)``."""

    def linear_rows(self, transcription):
        return sp.csc_matrix((0, transcription.num_variables)), np.zeros(0)

    def cone_rows(self, transcription):
        K, dim = transcription.time_steps, transcription.dim
        size = dim + 1
        # column k*dim + j (u_{k,j}) has one entry, -1 in row k*size + 1 + j; the M column has -1
        # in every row k*size; so that b - A x = (M, u_k - g) for every step k
        control_rows = (np.arange(K)[:, None] * size + 1 + np.arange(dim)[None, :]).reshape(-1)
        peak_rows = np.arange(K) * size
        indices = np.concatenate([control_rows, peak_rows])
        indptr = np.concatenate([np.arange(K * dim + 1), [K * dim + K]])
        A = sp.csc_matrix((-np.ones(indices.size), indices, indptr), shape=(K * size, transcription.num_variables))
        b = np.zeros((K, size))
        b[:, 1:] = -transcription.problem.gravity_vector[None, :]
        return A, b.reshape(-1), [size] * K


@lru_cache(maxsize=64)
def polygon_facets(dim: int, circle_segments: int) -> tuple[np.ndarray, float]:
    """Unit outward normals (``(F, dim)``) and offsets (``(F,)``) of the inscribed polygon/polyhedron
    of the unit circle/sphere: ``normals @ u <= offsets`` describes it."""
    n = circle_segments
    if dim == 2:
        angles = (np.arange(4 * n) + 0.5) * np.pi / (2 * n)
        normals = np.column_stack([np.cos(angles), np.sin(angles)])
        return normals, np.full(4 * n, np.cos(np.pi / (4 * n)))
    from scipy.spatial import ConvexHull

    longitudes = np.arange(4 * n) * np.pi / (2 * n)
    latitudes = np.arange(-n + 1, n) * np.pi / (2 * n)
    lon, lat = np.meshgrid(longitudes, latitudes)
    ring = np.column_stack([(np.cos(lat) * np.cos(lon)).ravel(), (np.cos(lat) * np.sin(lon)).ravel(), np.sin(lat).ravel()])
    vertices = np.vstack([ring, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
    hull = ConvexHull(vertices)
    normals = hull.equations[:, :3]
    offsets = -hull.equations[:, 3]
    # merge coplanar triangles into one facet row each
    key = np.round(np.column_stack([normals, offsets]), 9)
    _, unique = np.unique(key, axis=0, return_index=True)
    return normals[unique], offsets[unique]


class PolygonBound:
    """``a_l . (u_k - g) <= r_l M`` for every facet l of the inscribed polygon (n per quadrant)."""

    def __init__(self, circle_segments: int):
        self.circle_segments = int(circle_segments)

    def worst_radial_error(self) -> float:
        """Relative radial error of the inscribed 2-D polygon, ``1 - cos(pi / (4 n))``."""
        return 1.0 - np.cos(np.pi / (4 * self.circle_segments))

    def linear_rows(self, transcription):
        K, dim = transcription.time_steps, transcription.dim
        normals, offsets = polygon_facets(dim, self.circle_segments)
        block = sp.kron(sp.identity(K), sp.csc_matrix(normals))
        peak_column = sp.csc_matrix(np.tile(-offsets, K)[:, None])
        A = sp.hstack([block, peak_column]).tocsc()
        b = np.tile(normals @ transcription.problem.gravity_vector, K)
        return A, b

    def cone_rows(self, transcription):
        return None, None, []
