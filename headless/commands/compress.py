"""``compress MESH -o OUT.owv``: progressive wavelet layers of a mesh, with every layer measured."""

import os

from addon.choices import WAVELETS, parse_keep

from .. import cli, scene
from ..errors import Refused
from .bake import SIZES


def add_parser(sub):
    parser = sub.add_parser("compress", help="compress a mesh into a progressive .owv stream",
                            description="Parameterize MESH if needed, bake its geometry image and code it in "
                                        "nested wavelet layers; the report lists each layer with the length of "
                                        "the stream prefix that decodes to it.")
    parser.add_argument("mesh", metavar="MESH")
    parser.add_argument("-o", "--out", required=True, metavar="OUT.owv")
    target = parser.add_mutually_exclusive_group()
    target.add_argument("--keep", default="2,5,10,20", help="kept percentage of coefficients per layer (default 2,5,10,20)")
    target.add_argument("--bpv", type=float, help="one layer with the most coefficients within this rate (bits per vertex)")
    target.add_argument("--psnr", type=float, help="one layer with the fewest coefficients reaching this psnr (dB)")
    parser.add_argument("--size", type=int, default=257, help=f"geometry image side, one of {', '.join(map(str, SIZES))}")
    parser.add_argument("--wavelet", default="bior4.4", choices=[w[0] for w in WAVELETS],
                        help="mother wavelet of the 2D transform (default bior4.4, CDF 9/7)")
    parser.add_argument("--quant-bits", type=int, help="quantizer step = bounding-box diagonal / 2^bits (default: 12 "
                                                        "for --keep layers; with --bpv or --psnr the best of 4 to 12)")
    parser.add_argument("--self-contained", action="store_true",
                        help="also store connectivity and unfolded vertex positions, so decode needs no .blend")
    parser.add_argument("--no-surface-error", action="store_true", help="skip the remesh surface error (faster)")
    cli.add_mesh_options(parser)
    return parser


def run(args):
    from addon.ui.properties import stored_report

    if args.size not in SIZES:
        raise Refused(f"--size must be one of {', '.join(map(str, SIZES))}, not {args.size}")
    if not args.out.lower().endswith(".owv"):
        raise Refused(f"--out must name an .owv file, not {args.out}")
    if args.quant_bits is not None and not 4 <= args.quant_bits <= 30:
        raise Refused(f"--quant-bits must be between 4 and 30, not {args.quant_bits}")
    for name in ("bpv", "psnr"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise Refused(f"--{name} must be positive, not {value}")
    try:
        keep = parse_keep(args.keep)
    except ValueError as error:
        raise Refused(f"--keep: {error}") from None
    obj = scene.load_parameterized(args.mesh, "compress", args.close_holes)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    scene.run_operator("compress", filepath=os.path.abspath(args.out), size=str(args.size),
                       keep=",".join(f"{k:g}" for k in keep), target_bpv=args.bpv or 0.0,
                       target_psnr=args.psnr or 0.0, quant_bits=args.quant_bits or 0, wavelet=args.wavelet,
                       self_contained=args.self_contained, measure_surface=not args.no_surface_error,
                       close_holes=args.close_holes)
    report = stored_report(obj, "compression")
    for layer in report["layers"]:
        surface = f", surface psnr {layer['surface_psnr']:.2f} dB" if "surface_psnr" in layer else ""
        print(f"  layer {layer['label']}: {layer['bytes']} bytes ({layer['bpv']:.2f} bpv), psnr {layer['psnr']:.2f} dB, "
              f"mse {layer['mse']:.3g}, psnr_seed {layer['psnr_seed']:.2f}{surface}, {layer['quant_bits']}-bit quantizer")
    print(f"-> {args.out} ({os.path.getsize(args.out)} bytes)")
    return {"command": "compress", "mesh": args.mesh, "out": args.out, "compression": report}
