"""Helpers for operator tests in real bpy."""

import hashlib

import bpy
import numpy as np

from addon.blender import mesh_bridge
from headless import scene as harness_scene


def mesh_object(V, F, name="Mesh"):
    obj = mesh_bridge.new_mesh_object(bpy.context, name, V, F)
    harness_scene.select([obj])
    return obj


REPORTS = ("validation", "parameterization", "geometry_image", "compression", "deformation", "sequence")


def fingerprint(reports=False):
    """Hash of everything an OctaWave operator could change: meshes, keys, attributes, images
    (and with ``reports``, the stored OctaWave reports of every object)."""
    digest = hashlib.sha256()
    for obj in sorted(bpy.data.objects, key=lambda o: o.name):
        digest.update(f"object {obj.name} {obj.type} {tuple(obj.matrix_world.col[3])}".encode())
        for report in REPORTS if reports else ():
            digest.update(getattr(obj.octawave, f"{report}_json").encode())
    for mesh in sorted(bpy.data.meshes, key=lambda m: m.name):
        digest.update(mesh.name.encode())
        digest.update(mesh_bridge.vertex_positions(mesh).tobytes())
        loops = np.empty(len(mesh.loops), dtype=np.int32)
        mesh.loops.foreach_get("vertex_index", loops)
        digest.update(loops.tobytes())
        for attribute in mesh.attributes:
            digest.update(f"attr {attribute.name} {attribute.domain} {attribute.data_type}".encode())
        if mesh.shape_keys:
            for block in mesh.shape_keys.key_blocks:
                digest.update(block.name.encode())
                digest.update(mesh_bridge.shape_key_positions(block).tobytes())
    for image in sorted(bpy.data.images, key=lambda i: i.name):
        digest.update(f"image {image.name} {tuple(image.size)}".encode())
    return digest.hexdigest()
