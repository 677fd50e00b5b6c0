"""``demo``: the pipeline on the bundled demo asset, Spot the cow."""

import os

from addon.core.mesh_files import write_obj

from .. import cli, scene
from . import info

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEMO_MESH = os.path.join(REPO, "assets", "spot_low_resolution.obj")


def add_parser(sub):
    parser = sub.add_parser("demo", help="run the pipeline on the bundled demo mesh (Spot the cow)",
                            description="Validate, parameterize, bake and compress Spot the cow; write the sphere "
                                        "map, geometry image, remesh, .owv stream and a report to --out.")
    parser.add_argument("--out", default=os.path.join(REPO, "out", "demo"), help="output folder (default: out/demo)")
    cli.add_report_option(parser)
    return parser


def run(args):
    import bpy

    from addon.blender import mesh_bridge
    from addon.operators.parameterize import SPHERE_ATTRIBUTE
    from addon.ui.properties import stored_report

    os.makedirs(args.out, exist_ok=True)
    out = {name: os.path.join(args.out, name) for name in
           ("spot_sphere.obj", "spot_gim.exr", "spot_remesh.obj", "spot.owv", "spot.blend", "report.json")}
    (obj,) = scene.load_meshes(DEMO_MESH)
    validation = info.validate_loaded([obj], close_holes=False)[0]
    print(f"Spot the cow: {validation['vertices']} vertices, {validation['faces']} triangles, {validation['verdict']}")

    scene.run_operator("parameterize")
    sphere = stored_report(obj, "parameterization")
    write_obj(out["spot_sphere.obj"], mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE),
              mesh_bridge.mesh_arrays(obj)[1])
    print(f"sphere map: {sphere['flips']} flipped triangles, {100 * sphere['within_4x']:.1f}% of triangles within "
          f"4x area, angle distortion {sphere['angle_distortion_mean_deg']:.1f} deg, {sphere['seconds']:.2f} s")

    scene.run_operator("bake_geometry_image", size="257", filepath=out["spot_gim.exr"], add_remesh=True)
    image = stored_report(obj, "geometry_image")
    write_obj(out["spot_remesh.obj"], *mesh_bridge.mesh_arrays(bpy.data.objects[f"{obj.name} GIM remesh"]))
    print(f"geometry image: 257x257, round trip {image['psnr']:.2f} dB psnr")

    scene.select([obj])
    scene.run_operator("compress", filepath=out["spot.owv"], self_contained=True)
    compression = stored_report(obj, "compression")
    for layer in compression["layers"]:
        print(f"  layer {layer['label']:>4}: {layer['bytes']:>6} bytes, {layer['bpv']:6.2f} bpv, psnr {layer['psnr']:.2f} dB, "
              f"surface psnr {layer['surface_psnr']:.2f} dB")
    bpy.ops.wm.save_as_mainfile(filepath=out["spot.blend"])
    report = {"command": "demo", "mesh": DEMO_MESH, "validation": validation, "parameterization": sphere,
              "geometry_image": image, "compression": compression, "outputs": out}
    cli.write_report(args.report or out["report.json"], report)
    print(f"outputs in {args.out}: " + ", ".join(sorted(os.path.basename(p) for p in out.values())))
    return report
