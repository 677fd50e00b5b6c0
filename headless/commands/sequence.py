"""``sequence SRC -o OUT.owv``: a deformation sequence (a folder of frames or a .blend) into one stream."""

import os
import re

from .. import cli, scene
from ..errors import Refused

FRAME_SUFFIXES = (".obj", ".ply", ".off", ".stl")
FRAME_ROLE = "a frame must be one mesh"


def add_parser(sub):
    parser = sub.add_parser("sequence", help="compress a deformation sequence into one .owv stream",
                            description="SRC is a folder of frame files (sorted by the number in their names; "
                                        "the first is the rest layer) or a .blend whose active mesh has shape keys "
                                        "or an animation (--animation). The decoded layers are checked against the "
                                        "input and reported.")
    parser.add_argument("source", metavar="SRC")
    parser.add_argument("-o", "--out", required=True, metavar="OUT.owv")
    parser.add_argument("--mode", choices=("intra", "inter"), default="inter", help="layer prediction (default inter)")
    target = parser.add_mutually_exclusive_group()
    target.add_argument("--psnr", type=float, help="quality to reach, pooled over every layer (default 60 dB)")
    target.add_argument("--bpvf", type=float, help="rate to stay within, bits per vertex per frame")
    parser.add_argument("--key-interval", type=int, default=0, help="inter mode: an intra layer every K layers (0: first only)")
    parser.add_argument("--handles", type=float, default=8.0, metavar="PERCENT",
                        help="inter mode: most vertices sent as handles for layers that bend, turn or jiggle, "
                             "predicted by Laplacian editing or by interpolating the handles' offsets; rate control "
                             "tries 1, 2, 4 … %% up to this and keeps the best stream (default 8; 0: never)")
    parser.add_argument("--animation", action="store_true", help=".blend source: sample the animation, not shape keys")
    parser.add_argument("--frames", metavar="FIRST:LAST", help="frame range for --animation (default: the scene's)")
    parser.add_argument("--blend", metavar="OUT.blend", help="also save the scene with the keyed OW Frame shape keys")
    cli.add_mesh_options(parser)
    return parser


def frame_files(folder):
    """The frame files of ``folder`` sorted by the (last) number in their names."""
    names = [n for n in os.listdir(folder) if os.path.splitext(n)[1].lower() in FRAME_SUFFIXES]
    numbered = []
    for name in names:
        numbers = re.findall(r"\d+", os.path.splitext(name)[0])
        if not numbers:
            raise Refused(f"{name} in {folder} has no frame number in its name")
        numbered.append((int(numbers[-1]), name))
    if len(numbered) < 2:
        raise Refused(f"{folder} holds {len(numbered)} frame files; a sequence needs at least 2")
    if len({number for number, _ in numbered}) != len(numbered):
        raise Refused(f"{folder} has two frame files with the same number")
    return [os.path.join(folder, name) for _, name in sorted(numbered)]


def load_folder(folder):
    """Import the first frame as the object, named after the folder (what a refusal names),
    and every later one as a shape key ``Frame k``."""
    import numpy as np

    import bpy
    from addon.blender import mesh_bridge

    paths = frame_files(folder)
    obj = scene.single_mesh(scene.load_meshes(paths[0]), paths[0], FRAME_ROLE)
    obj.name = os.path.basename(os.path.normpath(folder))
    V0, F0 = mesh_bridge.mesh_arrays(obj)
    for k, path in enumerate(paths[1:], start=1):
        imported = scene.import_mesh_file(path)
        try:
            V, F = mesh_bridge.mesh_arrays(scene.single_mesh(imported, path, FRAME_ROLE))
            if len(V) != len(V0) or not np.array_equal(F, F0):
                raise Refused(f"{os.path.basename(path)} has {len(V)} vertices and {len(F)} triangles, the first "
                              f"frame {len(V0)} and {len(F0)}: a sequence needs the same connectivity in every frame")
            mesh_bridge.write_shape_key(obj, f"Frame {k}", V)
        finally:
            for other in imported:
                data = other.data
                bpy.data.objects.remove(other, do_unlink=True)
                if data is not None and data.users == 0:
                    bpy.data.meshes.remove(data)
    bpy.context.view_layer.update()
    scene.select([obj])
    return obj, len(paths)


def run(args):
    from addon.ui.properties import stored_report

    if not args.out.lower().endswith(".owv"):
        raise Refused(f"--out must name an .owv file, not {args.out}")
    if args.psnr is not None and not 20 <= args.psnr <= 80:
        raise Refused(f"--psnr must be between 20 and 80 dB, not {args.psnr}")
    if args.bpvf is not None and not args.bpvf > 0:
        raise Refused(f"--bpvf must be positive, not {args.bpvf}")
    if args.key_interval < 0:
        raise Refused(f"--key-interval must be 0 or more, not {args.key_interval}")
    if not 0 <= args.handles <= 25:
        raise Refused(f"--handles must be between 0 and 25 %, not {args.handles}")
    first = last = -1
    if args.frames:
        try:
            first, last = (int(part) for part in args.frames.split(":"))
        except ValueError:
            raise Refused(f"--frames must look like 1:48, not {args.frames}") from None
    if os.path.isdir(args.source):
        if args.animation:
            raise Refused("--animation needs a .blend source, not a folder of frames")
        obj, count = load_folder(args.source)
    elif args.source.lower().endswith(".blend"):
        obj = scene.load_meshes(args.source)[0]  # the .blend's active (or first) mesh
    else:
        raise Refused(f"{args.source} is neither a folder of frame files nor a .blend")
    from addon.blender import mesh_bridge
    from addon.operators.parameterize import SPHERE_ATTRIBUTE

    if mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE) is None:
        scene.run_operator("parameterize", close_holes=args.close_holes, add_shape_key=False)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    scene.run_operator("compress_sequence", filepath=os.path.abspath(args.out),
                       source="ANIMATION" if args.animation else "SHAPE_KEYS", frame_first=first, frame_last=last,
                       mode=args.mode, key_interval=args.key_interval, handle_percent=args.handles,
                       target="BPVF" if args.bpvf else "PSNR", target_psnr=args.psnr or 60.0,
                       target_bpvf=args.bpvf or 4.0, close_holes=args.close_holes)
    report = stored_report(obj, "sequence")
    if args.blend:
        import bpy

        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.blend), check_existing=False)
    print(f"{args.source}: {report['layers_count']} layers of {report['vertices']} vertices, {report['size']}² image, "
          f"{report['mode']} mode")
    print(f"  {report['bytes']} bytes ({report['bpvf']:.2f} bpvf; connectivity and map {report['mesh_bytes']} bytes), "
          f"psnr {report['psnr']:.2f} dB, KG error {report['kg_error']:.4f} %")
    print(f"-> {args.out}")
    return dict(report, command="sequence", source=args.source, out=args.out)
