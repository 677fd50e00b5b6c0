"""``bake MESH --size 257 --out GIM.exr``: the geometry image of a mesh as 32-bit OpenEXR."""

import os

from addon.core.mesh_files import write_obj

from .. import cli, scene
from ..errors import Refused

SIZES = (65, 129, 257, 513, 1025)


def add_parser(sub):
    parser = sub.add_parser("bake", help="bake a mesh into an octahedral geometry image (OpenEXR)",
                            description="Parameterize MESH when it has no sphere map yet, then bake its "
                                        "geometry image (raw xyz per pixel, row 0 at the bottom) to --out.")
    parser.add_argument("mesh", metavar="MESH")
    parser.add_argument("--out", "-o", required=True, metavar="GIM.exr", help="output OpenEXR file (32-bit float RGBA)")
    parser.add_argument("--size", type=int, default=257, help=f"image side, one of {', '.join(map(str, SIZES))} (default 257)")
    parser.add_argument("--remesh", metavar="REMESH.obj",
                        help="also write the closed regular mesh the geometry image describes")
    cli.add_mesh_options(parser)
    return parser


def run(args):
    import bpy

    from addon.blender import mesh_bridge
    from addon.operators.bake import remesh_name
    from addon.ui.properties import stored_report

    if args.size not in SIZES:
        raise Refused(f"--size must be one of {', '.join(map(str, SIZES))}, not {args.size}")
    if not args.out.lower().endswith(".exr"):
        raise Refused(f"--out must name an .exr file, not {args.out}")
    if args.remesh and not args.remesh.lower().endswith(".obj"):
        raise Refused(f"--remesh must name an .obj file, not {args.remesh}")
    obj = scene.load_parameterized(args.mesh, "bake", args.close_holes)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    scene.run_operator("bake_geometry_image", size=str(args.size), filepath=os.path.abspath(args.out),
                       close_holes=args.close_holes, add_remesh=bool(args.remesh))
    report = stored_report(obj, "geometry_image")
    if args.remesh:
        remeshed = bpy.data.objects[remesh_name(obj)]
        V, F = mesh_bridge.mesh_arrays(remeshed)
        write_obj(args.remesh, V, F, header=f"OctaWave {args.size}x{args.size} geometry-image remesh of "
                                            f"{os.path.basename(args.mesh)}")
        print(f"remesh: {len(V)} vertices, {len(F)} triangles -> {args.remesh}")
    print(f"{args.mesh}: {args.size}x{args.size} geometry image, round trip psnr {report['psnr']:.2f} dB "
          f"(mse {report['mse']:.3g}) -> {args.out}")
    return {"command": "bake", "mesh": args.mesh, "out": args.out, "geometry_image": report,
            "parameterization": stored_report(obj, "parameterization")}
