import numpy as np
import pytest

from addon.core.validate import validate_mesh
from headless.bench.scale import BUMPS, geodesic_sphere, uv_sphere


def longest_over_shortest_edge(V, F):
    edges = np.linalg.norm(V[F] - V[np.roll(F, 1, axis=1)], axis=2)
    return float((edges.max(axis=1) / edges.min(axis=1)).max())


@pytest.mark.parametrize("generate", [uv_sphere, geodesic_sphere])
def test_scale_meshes_are_closed_genus_0_surfaces_of_about_the_asked_size_on_the_bumpy_surface(generate):
    for faces in (2_000, 20_000):
        V, F = generate(faces)
        assert validate_mesh(V, F).accepted
        assert abs(len(F) - faces) <= 0.06 * faces
        # every vertex lies on the bumpy surface r = 1 + a·sin(kθ)·sin(lφ)
        a, k, l = BUMPS
        r = np.linalg.norm(V, axis=1)
        theta, phi = np.arccos(V[:, 2] / r), np.arctan2(V[:, 1], V[:, 0])
        assert np.allclose(r, 1 + a * np.sin(k * theta) * np.sin(l * phi))


def test_only_the_uv_spheres_triangles_get_thinner_as_it_gets_finer():
    uv = [longest_over_shortest_edge(*uv_sphere(faces)) for faces in (2_000, 20_000)]
    geodesic = [longest_over_shortest_edge(*geodesic_sphere(faces)) for faces in (2_000, 20_000)]
    assert uv[1] > 2.5 * uv[0]  # about √10: the polar needles' aspect grows like the ring count
    assert max(geodesic) < 2.0  # the geodesic sphere's bound at every size (1.96 at 500k faces)
