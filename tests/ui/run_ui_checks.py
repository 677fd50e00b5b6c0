"""Checks that need Blender's real window: modal operators, Esc, undo, the panel drawn by Blender.

Run by ``tools/debian_blender.sh`` in Debian's Blender under Xvfb:
``xvfb-run blender --enable-event-simulate --python tests/ui/run_ui_checks.py``. The script drives
the event loop from a timer: it starts the installed extension's operators with INVOKE_DEFAULT
in the 3D viewport, presses Esc with ``Window.event_simulate``, undoes with ``ed.undo``, and
exits 0 when every check passed (1 otherwise), printing one line per check.
"""

import os
import sys
import traceback

import bpy

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from tests.blender.helpers import fingerprint, mesh_object  # noqa: E402

DATA = os.environ.get("OCTAWAVE_DATA", os.path.join(os.path.dirname(REPO), "shared", "data"))
TIMEOUT = 300.0  # seconds any one wait may take
results = []


def check(name, passed, detail=""):
    results.append(passed)
    print(f"{'PASS' if passed else 'FAIL'} {name}{': ' + detail if detail else ''}", flush=True)


def read_obj(path):
    """Vertices and triangles of a plain triangle OBJ (the armadillo), without Blender's importer."""
    with open(path, encoding="utf-8") as handle:
        rows = [line.split() for line in handle if line.startswith(("v ", "f "))]
    V = np.array([r[1:4] for r in rows if r[0] == "v"], dtype=np.float64)
    F = np.array([[int(c.split("/")[0]) - 1 for c in r[1:4]] for r in rows if r[0] == "f"], dtype=np.int64)
    return V, F


def viewport():
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    return window, area, next(r for r in area.regions if r.type == "WINDOW")


def invoke(operator, **settings):
    window, area, region = viewport()
    with bpy.context.temp_override(window=window, area=area, region=region):
        return getattr(bpy.ops.octawave, operator)("INVOKE_DEFAULT", **settings)


def running(operator):
    return any(operator in op.bl_idname.lower() for op in viewport()[0].modal_operators)


def wait_until(condition):
    """Generator step: yield short sleeps until ``condition()`` holds (or the timeout)."""
    waited = 0.0
    while not condition() and waited < TIMEOUT:
        yield 0.1
        waited += 0.1


def press_escape():
    window = viewport()[0]
    window.event_simulate(type="ESC", value="PRESS")
    window.event_simulate(type="ESC", value="RELEASE")


def undo():
    window, area, region = viewport()
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.ed.undo()


def has_sphere():
    obj = bpy.data.objects.get("Armadillo")
    return obj is not None and obj.data.attributes.get("octawave_sphere") is not None


def steps():
    package = bpy.types.OCTAWAVE_OT_validate.__module__.rsplit(".operators", 1)[0]
    bpy.context.preferences.addons[package].preferences.use_cache = False  # every run computes
    V, F = read_obj(os.path.join(DATA, "meshes", "armadillo.obj"))
    mesh_object(V, F, "Armadillo")
    bpy.ops.ed.undo_push(message="scene ready")
    ready = fingerprint(reports=True)
    yield 0.5

    # Esc while the trust region runs: the operator ends and nothing changed.
    check("parameterize starts modal", invoke("parameterize") == {"RUNNING_MODAL"} and running("parameterize"))
    yield 1.0
    check("parameterize is still running after 1 s", running("parameterize"))
    press_escape()
    yield from wait_until(lambda: not running("parameterize"))
    check("Esc ends parameterize", not running("parameterize"))
    check("a cancelled parameterize changed nothing", fingerprint(reports=True) == ready and not has_sphere())

    # The same run to the end, then one undo step back to the scene as it was.
    invoke("parameterize")
    yield from wait_until(lambda: not running("parameterize"))
    check("parameterize finishes modally and writes the sphere map", has_sphere())
    done = fingerprint(reports=True)
    undo()
    yield 0.5
    check("undo restores the scene before parameterize", fingerprint(reports=True) == ready and not has_sphere())
    window, area, region = viewport()
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.ed.redo()
    yield 0.5
    check("redo brings the sphere map back", fingerprint(reports=True) == done)

    # Compress, cancelled while it measures its layers, then completed and undone.
    before = fingerprint(reports=True)
    check("compress starts modal", invoke("compress", filepath=os.path.join(bpy.app.tempdir, "a.owv"),
                                         measure_surface=True) == {"RUNNING_MODAL"})
    yield 0.3
    press_escape()
    yield from wait_until(lambda: not running("compress"))
    check("a cancelled compress changed nothing and wrote no file",
          fingerprint(reports=True) == before and not os.path.exists(os.path.join(bpy.app.tempdir, "a.owv")))
    bpy.ops.ed.undo_push(message="before bake")
    invoke("bake_geometry_image", size="129")
    yield from wait_until(lambda: not running("bake"))
    check("bake finishes modally", "OW GIM Armadillo" in bpy.data.images)
    undo()
    yield 0.5
    check("undo removes the baked image", "OW GIM Armadillo" not in bpy.data.images
          and fingerprint(reports=True) == before)

    # A sequence of shape keys: Esc during rate control, then a full run and its undo.
    from addon.blender import mesh_bridge

    obj = bpy.data.objects["Armadillo"]
    rest = mesh_bridge.vertex_positions(obj.data)
    mesh_bridge.write_shape_key(obj, "Basis", rest)
    for k in range(1, 4):
        mesh_bridge.write_shape_key(obj, f"Pose {k}", rest * (1 + 0.05 * k) + [0.0, 0.01 * k * k, 0.0])
    bpy.ops.ed.undo_push(message="shape keys")
    before = fingerprint(reports=True)
    stream = os.path.join(bpy.app.tempdir, "sequence.owv")
    check("compress sequence starts modal", invoke("compress_sequence", filepath=stream, target_psnr=70.0)
          == {"RUNNING_MODAL"})
    yield 0.5
    check("compress sequence is still running after 0.5 s", running("compress_sequence"))
    press_escape()
    yield from wait_until(lambda: not running("compress_sequence"))
    check("a cancelled sequence compression changed nothing and wrote no file",
          fingerprint(reports=True) == before and not os.path.exists(stream))
    invoke("compress_sequence", filepath=stream, target_psnr=60.0)
    yield from wait_until(lambda: not running("compress_sequence"))
    copy = bpy.data.objects.get("Armadillo OW Sequence")
    check("compress sequence finishes modally with keyed OW Frame layers", os.path.exists(stream) and copy is not None
          and [b.name for b in copy.data.shape_keys.key_blocks[1:]] == [f"OW Frame {k}" for k in range(4)])
    undo()
    yield 0.5
    check("undo removes the sequence copy", "Armadillo OW Sequence" not in bpy.data.objects
          and fingerprint(reports=True) == before)

    # The sidebar panel drawn by Blender itself, with its real layout.
    yield from panel_is_drawn()


def panel_is_drawn():
    """The sidebar shows one tab at a time and scripts cannot switch tabs, so the panel's own
    ``draw`` (and the preferences' layout) runs in a probe panel registered under the open tab."""
    main = bpy.types.OCTAWAVE_PT_main
    package = main.__module__.rsplit(".ui", 1)[0]
    preferences = __import__(package + ".preferences", fromlist=["draw_preferences"])
    drawn, errors = [], []

    def recording(self, context):
        try:
            main.draw(self, context)
            preferences.draw_preferences(self.layout.box(), preferences.get(context))
            drawn.append(type(self.layout).__name__)
        except Exception:  # noqa: BLE001 - reported as a failed check
            errors.append(traceback.format_exc())
            raise

    window, area, region = viewport()
    area.spaces.active.show_region_ui = True
    sidebar = next(r for r in area.regions if r.type == "UI")
    for _ in range(10):  # the sidebar knows its open tab once it has been drawn
        area.tag_redraw()
        yield 0.1
    tab = sidebar.active_panel_category
    probe = type("OCTAWAVE_PT_probe", (bpy.types.Panel,), {
        "bl_idname": "OCTAWAVE_PT_probe", "bl_label": "OctaWave (probe)", "bl_space_type": "VIEW_3D",
        "bl_region_type": "UI", "bl_category": tab if tab not in ("", "UNSUPPORTED") else "Item", "bl_order": 0,
        "draw": recording})
    bpy.utils.register_class(probe)
    try:
        for _ in range(30):
            area.tag_redraw()
            yield 0.1
            if drawn or errors:
                break
    finally:
        bpy.utils.unregister_class(probe)
    check("Blender draws the OctaWave panel and the preferences with a real UILayout", drawn[:1] == ["UILayout"] and not errors,
          errors[0].splitlines()[-1] if errors else f"drawn in tab '{probe.bl_category}': {drawn[:1]}")


def driver():
    """Timer callback: advance the steps; exit Blender with the verdict at the end."""
    try:
        return next(driver.steps)
    except StopIteration:
        pass
    except Exception:  # noqa: BLE001 - any error is a failed run
        traceback.print_exc()
        results.append(False)
    passed = bool(results) and all(results)
    print(f"UI checks: {sum(results)} of {len(results)} passed", flush=True)
    os._exit(0 if passed else 1)


driver.steps = steps()
bpy.app.timers.register(driver, first_interval=1.0)
