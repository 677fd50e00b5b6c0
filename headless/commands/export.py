"""``export IN.owv --gltf OUT.glb | --abc OUT.abc | --blend OUT.blend``: a stream through Blender's exporters."""

import os

from .. import cli, scene
from ..errors import Refused


def add_parser(sub):
    parser = sub.add_parser("export", help="import an .owv stream and save it with Blender's exporters",
                            description="A sequence stream becomes a mesh with keyed OW Frame shape keys: glTF "
                                        "morph targets with a weights animation, an Alembic vertex cache, or a .blend.")
    parser.add_argument("stream", metavar="IN.owv")
    out = parser.add_mutually_exclusive_group(required=True)
    out.add_argument("--gltf", metavar="OUT.glb", help="binary glTF (.glb) or glTF with a .gltf name")
    out.add_argument("--abc", metavar="OUT.abc", help="Alembic")
    out.add_argument("--blend", metavar="OUT.blend", help="a .blend file")
    cli.add_report_option(parser)
    return parser


def run(args):
    import bpy

    if not os.path.isfile(args.stream):
        raise Refused(f"no such file: {args.stream}")
    path = os.path.abspath(args.gltf or args.abc or args.blend)
    suffixes = (".glb", ".gltf") if args.gltf else (".abc",) if args.abc else (".blend",)
    if not path.lower().endswith(suffixes):
        raise Refused(f"{os.path.basename(path)} must end in {' or '.join(suffixes)}")
    if args.abc and not bpy.app.build_options.alembic:
        raise Refused(f"this Blender ({bpy.app.version_string}) was built without Alembic support")
    scene.empty_scene()
    scene.run_operator("import_owv", filepath=os.path.abspath(args.stream))
    obj = bpy.context.active_object
    os.makedirs(os.path.dirname(path), exist_ok=True)
    frames = (bpy.context.scene.frame_start, bpy.context.scene.frame_end)
    with scene.quiet_stdout():
        if args.gltf:
            bpy.ops.export_scene.gltf(filepath=path, export_format="GLB" if path.lower().endswith(".glb") else "GLTF_SEPARATE",
                                      use_selection=True, export_morph=True, export_animations=True,
                                      export_morph_normal=False, export_apply=False)
        elif args.abc:
            bpy.ops.wm.alembic_export(filepath=path, selected=True, start=frames[0], end=frames[1])
        else:
            bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False)
    if not os.path.isfile(path):
        raise Refused(f"Blender's exporter wrote nothing to {path}")
    keys = len(obj.data.shape_keys.key_blocks) - 1 if obj.data.shape_keys else 0
    print(f"{args.stream}: {keys} shape keys over frames {frames[0]}..{frames[1]} -> {path} "
          f"({os.path.getsize(path)} bytes)")
    return {"command": "export", "stream": args.stream, "out": path, "bytes": os.path.getsize(path),
            "shape_keys": keys, "frames": list(frames)}
