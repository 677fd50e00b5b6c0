"""``render-figures``: the README's pictures, made headless by the operators themselves.

Workbench renders of the armadillo (mesh, sphere map, geometry image, 2/5/10/20 % layers) and
of a cactus handle edit, captioned with the figures the operators reported, plus the codec and
sequence benchmarks' rate–distortion plots. ``manifest.json`` records a digest of the code that
made them; a test fails when the figures no longer match the code.
"""

import hashlib
import json
import os
import tempfile

import numpy as np

from .. import cli, scene

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEFAULT_OUT = os.path.join(REPO, "docs", "figures")
SUBJECT = ("meshes", "armadillo.obj")
DEFORM_SOURCE = ("sequences", "cactus")
DEFORM_LAYERS = 4
HANDLE_FRACTION = 0.02
PLOTS = ("codec", "sequence")
# What the pictures depend on: a change to any of these makes them stale.
SOURCES = ("addon/core", "headless/commands/figures.py", "headless/bench/codec.py", "headless/bench/sequence.py",
           "headless/bench/pca.py", "headless/bench/gltfpack.py", "headless/bench/data.py")


def code_digest(root=REPO):
    """SHA-256 over the sources the figures depend on (``SOURCES``), in a fixed order."""
    paths = []
    for source in SOURCES:
        path = os.path.join(root, source)
        paths += sorted(os.path.join(path, n) for n in os.listdir(path) if n.endswith(".py")) if os.path.isdir(path) else [path]
    digest = hashlib.sha256()
    for path in paths:
        digest.update(os.path.relpath(path, root).encode() + b"\0")
        with open(path, "rb") as handle:
            digest.update(handle.read().replace(b"\r\n", b"\n"))
    return digest.hexdigest()


def add_parser(sub):
    from ..bench.runner import DATA

    parser = sub.add_parser("render-figures", help="regenerate the README's pictures (Workbench, headless)",
                            description="Render the pipeline on the armadillo and a handle edit of the cactus with "
                                        "Workbench, caption them with the operators' reports, run the codec and "
                                        "sequence benchmarks for their plots, and write manifest.json.")
    parser.add_argument("--out", default=DEFAULT_OUT, help="folder for the PNGs (default: docs/figures)")
    parser.add_argument("--data", default=DATA, help="shared data folder")
    parser.add_argument("--size", type=int, default=420, help="pixels per rendered panel (default 420)")
    parser.add_argument("--no-plots", action="store_true", help="skip the benchmarks (their plots stay as they are)")
    cli.add_report_option(parser)
    return parser


def run(args):
    from ..bench.codec import ensure
    from ..errors import Refused

    digest = code_digest()  # of the code this run loads, even if files change while it runs
    if not 64 <= args.size <= 2048:
        raise Refused(f"--size must be between 64 and 2048 pixels, not {args.size}")
    for parts in (SUBJECT, DEFORM_SOURCE):
        if not os.path.exists(os.path.join(args.data, *parts)):
            raise Refused(f"{os.path.join(args.data, *parts)} is missing (give the shared data folder with --data)")
    ensure("matplotlib", "matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    os.makedirs(args.out, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        renderer = Renderer(work, args.size)
        numbers = {"pipeline": pipeline_figures(renderer, os.path.join(args.data, *SUBJECT), args.out),
                   "deformation": deformation_figure(renderer, os.path.join(args.data, *DEFORM_SOURCE), args.out)}
    if not args.no_plots:
        from ..bench import runner

        runner.main(list(PLOTS) + ["--data", args.data, "--plots", args.out])
    import bpy

    manifest = {"code_digest": digest, "blender": bpy.app.version_string, "plots_rerun": not args.no_plots,
                "figures": sorted(n for n in os.listdir(args.out) if n.endswith(".png")), "numbers": numbers}
    with open(os.path.join(args.out, "manifest.json"), "w", encoding="utf-8") as handle:
        json.dump(manifest, handle, indent=2)
    print(f"figures in {args.out}: {', '.join(manifest['figures'])}")
    return manifest


class Renderer:
    """Workbench stills of chosen objects through an orthographic camera that frames them."""

    def __init__(self, folder, size):
        self.folder, self.size, self.count = folder, size, 0

    def _prepare_scene(self):
        """Workbench settings and the camera, on whatever scene the operators left."""
        import bpy

        s = bpy.context.scene
        s.render.engine = "BLENDER_WORKBENCH"
        s.render.resolution_x = s.render.resolution_y = self.size
        s.render.film_transparent = True
        s.render.image_settings.file_format = "PNG"
        s.render.image_settings.color_mode = "RGBA"
        s.view_settings.view_transform = "Standard"
        s.display.render_aa = "8"
        shading = s.display.shading
        shading.light = "STUDIO"
        shading.show_cavity = True
        shading.cavity_type = "WORLD"
        if s.camera is None:
            s.camera = bpy.data.objects.new("Figure Camera", bpy.data.cameras.new("Figure Camera"))
            s.camera.data.type = "ORTHO"
            s.collection.objects.link(s.camera)
        return s

    def render(self, obj, view, up, colour=None):
        """Render ``obj`` (evaluated, shape keys applied) seen along ``view``; RGBA (size, size, 4)."""
        import bpy
        from mathutils import Matrix, Vector

        from addon.blender import mesh_bridge

        s = self._prepare_scene()
        for other in s.objects:
            other.hide_render = other is not obj and other.type != "CAMERA"
        shading = s.display.shading
        shading.color_type = "VERTEX" if colour is None else "SINGLE"
        if colour is not None:
            shading.single_color = colour
        V = mesh_bridge.mesh_arrays(obj, bpy.context.evaluated_depsgraph_get())[0] @ np.array(obj.matrix_world)[:3, :3].T
        view, up = Vector(view).normalized(), Vector(up).normalized()
        right = view.cross(up).normalized()
        up = right.cross(view)
        extent = [float(np.ptp(V @ np.array(axis))) for axis in (right, up)]
        centre = Vector(0.5 * (V.max(axis=0) + V.min(axis=0)) + np.array(obj.matrix_world.translation))
        camera = s.camera
        camera.data.ortho_scale = 1.08 * max(extent)
        camera.data.clip_end = 100.0 * max(extent + [1e-3])
        camera.matrix_world = Matrix.Translation(centre - view * 10.0 * max(extent)) @ Matrix(
            (right, up, -view)).transposed().to_4x4()
        self.count += 1
        s.render.filepath = os.path.join(self.folder, f"panel{self.count}.png")
        with scene.quiet_stdout():
            bpy.ops.render.render(write_still=True)
        import matplotlib.image

        return matplotlib.image.imread(s.render.filepath)


def colour_by_position(obj, V, highlight=None):
    """Colour attribute: positions scaled to 0–1 by the bounding box (the geometry image preview's
    colours), or grey with ``highlight`` vertices red."""
    mesh = obj.data
    attribute = mesh.color_attributes.new("OW Figure", "FLOAT_COLOR", "POINT")
    if highlight is None:
        lo, hi = V.min(axis=0), V.max(axis=0)
        rgb = (V - lo) / np.where(hi > lo, hi - lo, 1.0)
    else:
        rgb = np.full((len(V), 3), 0.72)
        rgb[highlight] = (0.85, 0.1, 0.1)
    attribute.data.foreach_set("color", np.column_stack([rgb, np.ones(len(V))]).astype(np.float32).ravel())
    mesh.color_attributes.active_color = attribute


def show_key(obj, name):
    """Show only shape key ``name`` at full weight (None: the basis)."""
    for block in obj.data.shape_keys.key_blocks[1:]:
        block.value = 1.0 if block.name == name else 0.0


def strip(panels, captions, path, title=None):
    """Panels side by side with a caption under each, as one PNG."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 3.1 if title else 2.9), squeeze=False)
    for axis, panel, caption in zip(axes[0], panels, captions):
        axis.imshow(panel, interpolation="lanczos" if panel.shape[0] > 300 else "nearest")
        axis.set_axis_off()
        axis.set_title(caption, fontsize=8, y=-0.04, va="top")
    if title:
        figure.suptitle(title, fontsize=10)
    figure.subplots_adjust(left=0.01, right=0.99, top=0.9 if title else 0.98, bottom=0.17, wspace=0.04)
    figure.savefig(path, dpi=110, transparent=False, facecolor="white")
    plt.close(figure)
    return path


def pipeline_figures(renderer, path, out):
    """``pipeline.png`` (mesh, sphere map, geometry image) and ``layers.png`` (2/5/10/20 %)."""
    import bpy

    from addon.blender import mesh_bridge
    from addon.ui.properties import stored_report

    scene.empty_scene()
    (obj,) = scene.load_meshes(path)
    V, F = mesh_bridge.mesh_arrays(obj)
    scene.run_operator("parameterize", add_shape_key=True)
    scene.run_operator("bake_geometry_image", size="257", add_preview=True)
    scene.run_operator("compress", size="257", keep="2,5,10,20", measure_surface=True)
    sphere, image = stored_report(obj, "parameterization"), stored_report(obj, "geometry_image")
    layers = stored_report(obj, "compression")["layers"]
    colour_by_position(obj, V)
    view, up = (0, 0, -1), (0, 1, 0)  # its front
    show_key(obj, None)
    mesh_panel = renderer.render(obj, view, up)
    show_key(obj, "OW Sphere")
    sphere_panel = renderer.render(obj, view, up)
    preview = bpy.data.images[f"OW GIM {obj.name} Preview"]
    n = preview.size[0]
    gim = np.array(preview.pixels[:]).reshape(n, n, 4)[::-1]
    strip([mesh_panel, sphere_panel, gim],
          [f"armadillo: {len(V):,} vertices", f"sphere map: {sphere['flips']} flips,\n"
           f"{100 * sphere['within_4x']:.2f} % of triangles within 4× area",
           f"{n}² geometry image (xyz as rgb),\nround trip {image['psnr']:.1f} dB"],
          os.path.join(out, "pipeline.png"))
    panels = []
    for layer in layers:
        show_key(obj, f"OW LOD {layer['label']}")
        panels.append(renderer.render(obj, view, up, colour=(0.8, 0.78, 0.74)))
    show_key(obj, None)
    panels.append(renderer.render(obj, view, up, colour=(0.8, 0.78, 0.74)))
    strip(panels, [f"{layer['label']} of the coefficients\n{layer['bytes']:,} B, {layer['bpv']:.1f} bpv, "
                   f"{layer['psnr']:.1f} dB" for layer in layers] + ["original"], os.path.join(out, "layers.png"))
    return {"vertices": len(V), "faces": len(F), "flips": sphere["flips"], "within_4x": sphere["within_4x"],
            "round_trip_psnr": image["psnr"],
            "layers": [{k: layer[k] for k in ("label", "bytes", "bpv", "psnr")} for layer in layers]}


def deformation_figure(renderer, folder, out):
    """``deformation.png``: cactus pose 0, the OW Deform layers towards the most distant pose
    (2 % farthest-point handles), and that true pose."""
    import bpy

    from addon.blender import mesh_bridge
    from addon.core.metrics import bbox_diagonal
    from addon.core.wavelet_network import farthest_points
    from addon.ui.properties import stored_report

    from ..bench.sequence import sequence_frames

    scene.empty_scene()
    frames, F = sequence_frames(folder)
    far = int(np.argmax(np.abs(frames - frames[0]).max(axis=(1, 2))))
    rest, goal = frames[0], frames[far]
    obj = mesh_bridge.new_mesh_object(bpy.context, "Cactus", rest, F)
    scene.select([obj])
    handles = farthest_points(rest, int(round(HANDLE_FRACTION * len(rest))))
    mesh_bridge.set_vertex_group(obj, "OW Handles", handles)
    mesh_bridge.write_shape_key(obj, "Basis", rest)
    mesh_bridge.write_shape_key(obj, "True Pose", goal)
    scene.run_operator("deform", target_kind="SHAPE_KEY", target_name="True Pose", layers=DEFORM_LAYERS)
    report = stored_report(obj, "deformation")
    deformed = mesh_bridge.shape_key_positions(obj.data.shape_keys.key_blocks[f"OW Deform {DEFORM_LAYERS}"])
    error = float(np.sqrt(np.mean(np.sum((deformed - goal) ** 2, axis=1))) / bbox_diagonal(goal))
    colour_by_position(obj, rest, highlight=handles)
    view, up = (0, 1, 0), (0, 0, 1)
    names = [None] + [f"OW Deform {k}" for k in range(1, DEFORM_LAYERS + 1)] + ["True Pose"]
    panels = []
    for name in names:
        show_key(obj, name)
        panels.append(renderer.render(obj, view, up))
    captions = ([f"pose 0, {len(handles)} handles"]
                + [f"OW Deform {k}: t = {k}/{DEFORM_LAYERS}" for k in range(1, DEFORM_LAYERS + 1)]
                + [f"true pose {far}\n(layer {DEFORM_LAYERS} off by {100 * error:.3f} % of d)"])
    strip(panels, captions, os.path.join(out, "deformation.png"))
    return {"pose": far, "handles": len(handles), "rms_over_d": error, "setup_seconds": report["setup_seconds"]}
