"""The gltfpack peer: the sequence as Blender glTF morph targets, packed with ``gltfpack -cc``,
then unpacked by gltfpack itself (``-noq``) and read back with Blender's glTF importer."""

import os
import shutil
import subprocess

import numpy as np
from scipy.spatial import cKDTree

from addon.core.metrics import bits_per_vertex_frame, sequence_errors

VERSION = "1.3.0"


def ensure_gltfpack(out):
    """``gltfpack`` from npm under ``out/peers`` (benchmark only); None when npm cannot get it."""
    prefix = os.path.join(out, "peers", "npm")
    tool = os.path.join(prefix, "node_modules", ".bin", "gltfpack")
    if not os.path.exists(tool):
        if shutil.which("npm") is None:
            return None
        result = subprocess.run(["npm", "install", "--silent", "--prefix", prefix, f"gltfpack@{VERSION}"],
                                capture_output=True, text=True)
        if result.returncode != 0 or not os.path.exists(tool):
            print(f"gltfpack unavailable: {result.stderr.strip()[-200:]}")
            return None
    return tool


def gltfpack_point(frames, F, out):
    import bpy

    from addon.blender import mesh_bridge
    from addon.operators.sequence import write_frame_keys

    tool = ensure_gltfpack(out)
    if tool is None:
        return None
    work = os.path.join(out, "peers", "gltf")
    os.makedirs(work, exist_ok=True)
    source, packed, plain = (os.path.join(work, name) for name in ("source.glb", "packed.glb", "plain.glb"))
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = mesh_bridge.new_mesh_object(bpy.context, "sequence", frames[0], F)
    write_frame_keys(obj, frames, 1)
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, len(frames)
    bpy.ops.export_scene.gltf(filepath=source, export_format="GLB", export_morph=True, export_animations=True,
                              export_morph_normal=False)
    subprocess.run([tool, "-i", source, "-o", packed, "-cc"], check=True, capture_output=True)
    subprocess.run([tool, "-i", packed, "-o", plain, "-noq"], check=True, capture_output=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=plain)
    (mesh,) = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    keys = mesh.data.shape_keys.key_blocks
    M = np.array(mesh.matrix_world)  # gltfpack moves its dequantization into the node transform
    decoded = np.stack([mesh_bridge.shape_key_positions(block) @ M[:3, :3].T + M[:3, 3] for block in list(keys)[1:]])
    order = cKDTree(decoded[0]).query(frames[0])[1]  # gltfpack and the importer may reorder vertices
    errors = sequence_errors(frames, decoded[:, order])
    size = os.path.getsize(packed)
    return {"peer": "glTF morph targets + gltfpack -cc", "bytes": size,
            "bpvf": bits_per_vertex_frame(size, frames.shape[1], len(frames)), "psnr": errors["psnr"],
            "kg_error": errors["kg_error"]}
