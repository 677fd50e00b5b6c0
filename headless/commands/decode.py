"""``decode IN.owv -o OUT.obj``: a layer of a stream as a mesh (no Blender scene involved)."""

import os

from addon.core.compress import decode
from addon.core.mesh_files import write_obj
from addon.core.owv_stream import OwvError
from addon.core.remesh import remesh

from ..errors import Refused
from .. import cli

MAX_STREAM = 1 << 31


def add_parser(sub):
    parser = sub.add_parser("decode", help="decode a layer of an .owv stream to OBJ",
                            description="Without --remesh, the original-connectivity mesh in the input's vertex "
                                        "order (self-contained streams); with --remesh, the regular mesh the "
                                        "geometry image describes.")
    parser.add_argument("stream", metavar="IN.owv")
    parser.add_argument("-o", "--out", required=True, metavar="OUT.obj")
    parser.add_argument("--layer", type=int, help="layer to decode, from 0 (default: the last one)")
    parser.add_argument("--remesh", action="store_true", help="write the geometry image's own regular mesh")
    cli.add_report_option(parser)
    return parser


def run(args):
    if not os.path.isfile(args.stream):
        raise Refused(f"no such file: {args.stream}")
    if os.path.getsize(args.stream) > MAX_STREAM:
        raise Refused(f"{args.stream} is larger than any stream OctaWave writes")
    if not args.out.lower().endswith(".obj"):
        raise Refused(f"--out must name an .obj file, not {args.out}")
    if args.layer is not None and args.layer < 0:
        raise Refused(f"--layer counts from 0, not {args.layer}")
    with open(args.stream, "rb") as handle:
        data = handle.read()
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
