"""``decode IN.owv -o OUT.obj`` (a layer of a mesh stream) or ``-o FRAMES_DIR`` (every layer of a
sequence stream, one OBJ each); no Blender scene involved."""

import os

from addon.core.compress import decode
from addon.core.mesh_files import write_obj
from addon.core.owv_stream import OwvError
from addon.core.remesh import remesh
from addon.core.sequence_codec import decode_sequence, is_sequence_stream

from ..errors import Refused
from .. import cli

NEEDS_BLENDER = False  # core decoders only: the harness skips loading bpy (about a second)
MAX_STREAM = 1 << 31


def add_parser(sub):
    parser = sub.add_parser("decode", help="decode a layer of an .owv stream (or every layer of a sequence) to OBJ",
                            description="Without --remesh, the original-connectivity mesh in the input's vertex "
                                        "order (self-contained streams); with --remesh, the regular mesh the "
                                        "geometry image describes. A sequence stream decodes to a folder with one "
                                        "OBJ per layer (frame_0000.obj …), in the input's vertex order.")
    parser.add_argument("stream", metavar="IN.owv")
    parser.add_argument("-o", "--out", required=True, metavar="OUT.obj|FRAMES_DIR")
    parser.add_argument("--layer", type=int, help="layer to decode, from 0 (default: the last one)")
    parser.add_argument("--remesh", action="store_true", help="write the geometry image's own regular mesh")
    cli.add_report_option(parser)
    return parser


def run(args):
    if not os.path.isfile(args.stream):
        raise Refused(f"no such file: {args.stream}")
    if os.path.getsize(args.stream) > MAX_STREAM:
        raise Refused(f"{args.stream} is larger than any stream OctaWave writes")
    if args.layer is not None and args.layer < 0:
        raise Refused(f"--layer counts from 0, not {args.layer}")
    with open(args.stream, "rb") as handle:
        data = handle.read()
    try:
        if is_sequence_stream(data):
            return _decode_sequence(args, data)
    except OwvError as error:
        raise Refused(f"{os.path.basename(args.stream)}: {error}") from None
    if not args.out.lower().endswith(".obj"):
        raise Refused(f"--out must name an .obj file, not {args.out}")
    try:
        decoded = decode(data, layer=args.layer)
        V, F = remesh(decoded.positions, decoded.header.size) if args.remesh else decoded.original_mesh()
    except OwvError as error:
        raise Refused(f"{os.path.basename(args.stream)}: {error}") from None
    layer = decoded.layers - 1 if args.layer is None else args.layer
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_obj(args.out, V, F, header=f"OctaWave layer {layer} of {os.path.basename(args.stream)}")
    print(f"{args.stream}: layer {layer} of {decoded.layers}, {len(V)} vertices, {len(F)} triangles -> {args.out}")
    return {"command": "decode", "stream": args.stream, "layer": layer, "layers": decoded.layers,
            "vertices": len(V), "faces": len(F), "out": args.out}


def _decode_sequence(args, data):
    if args.out.lower().endswith(".obj") or (os.path.exists(args.out) and not os.path.isdir(args.out)):
        raise Refused(f"{os.path.basename(args.stream)} is a sequence: --out must name a folder, not {args.out}")
    if args.remesh:
        raise Refused("--remesh applies to single-mesh streams, not sequences")
    decoded = decode_sequence(data)
    layers = range(len(decoded.frames)) if args.layer is None else [args.layer]
    if args.layer is not None and args.layer >= len(decoded.frames):
        raise Refused(f"layer {args.layer} requested, the stream holds {len(decoded.frames)}")
    os.makedirs(args.out, exist_ok=True)
    for k in layers:
        write_obj(os.path.join(args.out, f"frame_{k:04d}.obj"), decoded.frames[k], decoded.faces,
                  header=f"OctaWave sequence layer {k} of {os.path.basename(args.stream)}")
    print(f"{args.stream}: {len(layers)} of {len(decoded.frames)} layers, {decoded.header.vertices} vertices -> {args.out}")
    return {"command": "decode", "stream": args.stream, "layers": len(decoded.frames), "written": len(layers),
            "vertices": decoded.header.vertices, "faces": len(decoded.faces), "out": args.out}
