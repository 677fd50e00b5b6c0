"""``deform MESH --target TARGET --handles IDS.txt -o OUT_DIR|OUT.blend``: handle editing in layers."""

import os

import numpy as np

from .. import cli, scene
from ..errors import Refused


def add_parser(sub):
    parser = sub.add_parser("deform", help="move handle vertices to a target's and write the layers in between",
                            description="The handles (0-based vertex indices, whitespace or comma separated) go to "
                                        "the same vertices of TARGET, which must have MESH's vertex count; the "
                                        "wavelet network and Laplacian editing fill in every other vertex. With "
                                        "--target-handles, MESH morphs onto TARGET's surface instead. Layers "
                                        "t = 1/K … 1 are written as OBJ files (input vertex order) or a .blend.")
    parser.add_argument("mesh", metavar="MESH")
    parser.add_argument("--target", required=True, metavar="TARGET", help="mesh file with the handles' targets")
    parser.add_argument("--handles", required=True, metavar="IDS.txt", help="handle (or feature) vertex indices")
    parser.add_argument("--target-handles", metavar="IDS.txt",
                        help="morph mode: the TARGET's feature vertices, in the order of --handles; TARGET may then "
                             "have any connectivity (both meshes are parameterized)")
    parser.add_argument("--roi", metavar="IDS.txt", help="region-of-interest vertex indices (default: grown from the handles)")
    parser.add_argument("--roi-radius", type=float, default=0.25,
                        help="without --roi: edge-path radius around the handles / bounding-box diagonal (default 0.25)")
    parser.add_argument("--layers", type=int, default=5, help="layers K (default 5)")
    parser.add_argument("--wavelets", type=int, default=15, help="wavelet-network hidden units (default 15; 0: none)")
    parser.add_argument("--rotation-iterations", type=int, default=10, help="rotation re-estimations per layer (default 10)")
    parser.add_argument("-o", "--out", required=True, metavar="OUT_DIR|OUT.blend")
    cli.add_mesh_options(parser)
    return parser


def read_indices(path, n, what):
    """Distinct vertex indices from a text file, each checked against the vertex count ``n``."""
    if not os.path.isfile(path):
        raise Refused(f"no such file: {path}")
    with open(path, encoding="utf-8", errors="replace") as handle:
        words = handle.read().replace(",", " ").split()
    try:
        indices = np.array([int(word) for word in words], dtype=np.int64)
    except ValueError:
        raise Refused(f"{os.path.basename(path)}: {what} must be whole numbers (0-based vertex indices)") from None
    if len(indices) == 0:
        raise Refused(f"{os.path.basename(path)} lists no {what}")
    if indices.min() < 0 or indices.max() >= n:
        raise Refused(f"{os.path.basename(path)}: {what} must lie in 0..{n - 1}, found {int(indices.min())}..{int(indices.max())}")
    if len(np.unique(indices)) != len(indices):
        raise Refused(f"{os.path.basename(path)} lists a vertex twice")
    return indices


def run(args):
    import bpy

    from addon.blender import mesh_bridge
    from addon.core.mesh_files import write_obj
    from addon.core.model_layers import MAX_ROTATION_ITERATIONS, MAX_UNITS
    from addon.operators.deform import FEATURES_GROUP, HANDLES_GROUP, MAX_LAYERS, ROI_GROUP
    from addon.operators.parameterize import SPHERE_ATTRIBUTE
    from addon.ui.properties import stored_report

    if (not 1 <= args.layers <= MAX_LAYERS or not 0 <= args.wavelets <= MAX_UNITS
            or not 0 <= args.rotation_iterations <= MAX_ROTATION_ITERATIONS):
        raise Refused(f"--layers must be 1 to {MAX_LAYERS}, --wavelets 0 to {MAX_UNITS}, "
                      f"--rotation-iterations 0 to {MAX_ROTATION_ITERATIONS}")
    to_blend = args.out.lower().endswith(".blend")
    if not to_blend and os.path.exists(args.out) and not os.path.isdir(args.out):
        raise Refused(f"--out must be a folder or a .blend file, not {args.out}")
    obj = scene.single_mesh(scene.load_meshes(args.mesh), args.mesh, "deform takes one")
    n = len(obj.data.vertices)
    handles = read_indices(args.handles, n, "handles")
    roi = read_indices(args.roi, n, "region vertices") if args.roi else None
    target = scene.single_mesh(scene.import_mesh_file(args.target), args.target, "the target must be one mesh")
    morph = args.target_handles is not None
    if not morph and len(target.data.vertices) != n:
        raise Refused(f"{os.path.basename(args.target)} has {len(target.data.vertices)} vertices, {os.path.basename(args.mesh)} "
                      f"{n}: the target must list the same vertices, or give --target-handles to morph onto it")
    if morph:
        target_handles = read_indices(args.target_handles, len(target.data.vertices), "target features")
        if len(target_handles) != len(handles):
            raise Refused(f"--handles lists {len(handles)} vertices and --target-handles {len(target_handles)}: "
                          "feature pairs need the same count")
        mesh_bridge.set_vertex_group(obj, FEATURES_GROUP, handles, ordered=True)
        mesh_bridge.set_vertex_group(target, FEATURES_GROUP, target_handles, ordered=True)
        for mesh_object in (target, obj):
            if mesh_bridge.read_point_vectors(mesh_object.data, SPHERE_ATTRIBUTE) is None:
                scene.select([mesh_object])
                scene.run_operator("parameterize", close_holes=args.close_holes, add_shape_key=False)
    else:
        mesh_bridge.set_vertex_group(obj, HANDLES_GROUP, handles)
    if roi is not None:
        mesh_bridge.set_vertex_group(obj, ROI_GROUP, roi)
    scene.select([obj])
    scene.run_operator("deform", mode="MORPH" if morph else "HANDLES", target_kind="OBJECT", target_name=target.name,
                       layers=args.layers, wavelets=args.wavelets, rotation_iterations=args.rotation_iterations,
                       roi_radius=min(max(args.roi_radius, 0.001), 1.0), close_holes=args.close_holes)
    report = stored_report(obj, "deformation")
    blocks = [b for b in obj.data.shape_keys.key_blocks if b.name.startswith("OW Deform ")]
    if to_blend:
        bpy.data.objects.remove(target)
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.out), check_existing=False)
    else:
        os.makedirs(args.out, exist_ok=True)
        F = mesh_bridge.mesh_arrays(obj)[1]
        for k, block in enumerate(blocks, start=1):
            write_obj(os.path.join(args.out, f"deform_{k:04d}.obj"), mesh_bridge.shape_key_positions(block), F,
                      header=f"OctaWave deformation layer {k} of {len(blocks)}")
    network = report["network"]
    if network:
        families = ", ".join(f"{k} {v}" for k, v in network["units_per_family"].items() if v)
        print(f"  network: {network['units']} units ({families}), training rms {network['rms']:.3g}, "
              f"{network['iterations']} LM iterations, {network['seconds']:.2f} s")
    for k, layer in enumerate(report["layers"], start=1):
        extra = (f"fixed distortion {layer['fixed_distortion']:.3g}, {layer['seconds']:.2f} s" if "seconds" in layer
                 else f"network alignment error {layer['network_alignment_error']:.3g}")
        print(f"  layer {k} (t = {layer['t']:.3f}): feature alignment error {layer['feature_alignment_error']:.3g}, {extra}")
    print(f"-> {args.out}")
    return dict(report, command="deform", mesh=args.mesh, target=args.target, out=args.out)
