"""The closed mesh a geometry image describes: its pixel grid, glued along the border.

The octahedral square's border is mirror-symmetric about each side's midpoint and its four
corners are one point (the south pole), so gluing pixel ``(row, j)`` of each side to pixel
``(row, size-1-j)`` (and likewise for columns) closes the grid into a sphere: ``size² -
2·size + 3`` vertices and ``2·(size-1)²`` triangles. Each cell's diagonal runs parallel to the
octahedron's edge in its quadrant, so the equator is made of mesh edges.
"""

import numpy as np

from .octahedral import check_image_size


def grid_topology(size):
    """Connectivity of the glued grid.

    Returns
    -------
    pixel_vertex : (size², int64)
        Vertex of each pixel (row-major, row 0 at v = -1); mirrored border pixels share one.
    F : (2·(size-1)², 3) int64
        Counter-clockwise triangles in (u, v), which is outward on the sphere.
    """
    check_image_size(size)
    n = size
    row, col = np.divmod(np.arange(n * n), n)
    canonical_row, canonical_col = row.copy(), col.copy()
    on_top_or_bottom = (row == 0) | (row == n - 1)
    canonical_col[on_top_or_bottom] = np.minimum(col, n - 1 - col)[on_top_or_bottom]
    on_left_or_right = (col == 0) | (col == n - 1)
    canonical_row[on_left_or_right] = np.minimum(row, n - 1 - row)[on_left_or_right]
    corner = on_top_or_bottom & on_left_or_right
    canonical_row[corner], canonical_col[corner] = 0, 0
    _, pixel_vertex = np.unique(canonical_row * n + canonical_col, return_inverse=True)

    r, c = np.divmod(np.arange((n - 1) * (n - 1)), n - 1)
    p00, p01 = r * n + c, r * n + c + 1
    p10, p11 = p00 + n, p01 + n
    half = (n - 1) / 2
    main = (c + 0.5 - half) * (r + 0.5 - half) < 0  # quadrants II and IV
    first = np.where(main[:, None], np.stack([p00, p01, p11], 1), np.stack([p00, p01, p10], 1))
    second = np.where(main[:, None], np.stack([p00, p11, p10], 1), np.stack([p01, p11, p10], 1))
    F = pixel_vertex[np.concatenate([first, second])]
    return pixel_vertex.astype(np.int64), F.astype(np.int64)


def remesh(positions, size):
    """Vertices and triangles of the surface a geometry image holds.

    Parameters
    ----------
    positions : (size², 3) float   the image's xyz, row-major, row 0 at the bottom
    size : int

    Returns
    -------
    V : (size² - 2·size + 3, 3) float64   mirrored border pixels averaged
    F : (2·(size-1)², 3) int64
    """
    pixel_vertex, F = grid_topology(size)
    count = np.bincount(pixel_vertex)
    V = np.stack([np.bincount(pixel_vertex, weights=np.asarray(positions)[:, d]) for d in range(3)], axis=1)
    return V / count[:, None], F
