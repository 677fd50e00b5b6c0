"""Settings and per-object results, as PropertyGroups."""

import json

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ..choices import WAVELETS
from ..operators.bake import IMAGE_SIZES
from ..operators.common import PARAMETERIZE_METHODS
from ..operators.compress import LOD_PREFIX
from ..operators.deform import MODES as DEFORM_MODES, TARGET_KINDS as DEFORM_TARGETS
from ..operators.sequence import MODES as SEQUENCE_MODES, SOURCES as SEQUENCE_SOURCES


def show_lod(state, context):
    """``update`` of Show Layer: the k-th ``OW LOD`` key at full weight, the others at 0."""
    keys = state.id_data.data.shape_keys
    lods = [b for b in keys.key_blocks if b.name.startswith(LOD_PREFIX)] if keys is not None else []
    for k, block in enumerate(lods, start=1):
        block.value = 1.0 if k == state.shown_layer else 0.0


class OCTAWAVE_PG_object_state(bpy.types.PropertyGroup):
    """What OctaWave last measured on one object (read by the panel and the harness)."""

    shown_layer: IntProperty(
        name="Show Layer", default=0, min=0, max=64, update=show_lod,
        description="Scrub through the compressed layers: 0 shows the mesh itself, k its k-th OW LOD shape key alone",
    )

    validation_json: StringProperty(
        name="Validation Report",
        description="JSON report of the last validation of this mesh (counts of every defect)",
        default="",
    )
    parameterization_json: StringProperty(
        name="Parameterization Report",
        description="JSON report of the last sphere map of this mesh (flips, distortion, seconds)",
        default="",
    )
    compression_json: StringProperty(
        name="Compression Report",
        description="JSON report of the last compression of this mesh (bytes, bpv and errors per layer)",
        default="",
    )
    deformation_json: StringProperty(
        name="Deformation Report",
        description="JSON report of the last deformation of this mesh (network units per family, timings, errors per layer)",
        default="",
    )
    sequence_json: StringProperty(
        name="Sequence Report",
        description="JSON report of the last sequence compression of this mesh (bytes, bpvf, psnr, KG error per layer)",
        default="",
    )
    geometry_image_json: StringProperty(
        name="Geometry Image Report",
        description="JSON report of the last geometry-image bake of this mesh (size, round-trip error, seconds)",
        default="",
    )


def stored_report(obj, kind):
    """The last ``kind`` report ("validation", "parameterization") of ``obj``, or None.

    A plain function, not a PropertyGroup method: the Blender 4.2 module crashes at exit
    when a registered PropertyGroup has Python methods.
    """
    text = getattr(obj.octawave, f"{kind}_json")
    return json.loads(text) if text else None


def validation_report(obj):
    """The last validation report of ``obj`` as a dict, or None when never validated."""
    return stored_report(obj, "validation")


PRESETS = (
    ("PREVIEW", "Preview", "Small images and few layers: quick to compute, coarse"),
    ("BALANCED", "Balanced", "257² images, 2/5/10/20 % layers, 60 dB sequences"),
    ("HIGH", "High Fidelity", "513² images, 5/10/20/50 % layers, 70 dB sequences"),
)
PRESET_VALUES = {
    "PREVIEW": {"image_size": "129", "compress_keep": "2,5,10", "sequence_psnr": 50.0},
    "BALANCED": {"image_size": "257", "compress_keep": "2,5,10,20", "sequence_psnr": 60.0},
    "HIGH": {"image_size": "513", "compress_keep": "5,10,20,50", "sequence_psnr": 70.0},
}


def apply_preset(settings, context):
    """``update`` of the preset: set the image size, layers and sequence quality it stands for."""
    for name, value in PRESET_VALUES[settings.preset].items():
        setattr(settings, name, value)


class OCTAWAVE_PG_settings(bpy.types.PropertyGroup):
    """Scene-wide settings that the panel passes to the operators."""

    initialized: BoolProperty(
        name="Initialized", default=False, options={"HIDDEN"},
        description="Set once the scene took the defaults from the add-on's preferences",
    )
    preset: EnumProperty(
        name="Preset", description="Set the image size, compression layers and sequence quality together",
        items=PRESETS, default="BALANCED", update=apply_preset,
    )
    close_holes: BoolProperty(
        name="Close Holes",
        description=(
            "Accept meshes whose only defect is open boundary loops by closing each loop with "
            "a temporary fan; the added vertices never reach any output"
        ),
        default=False,
    )
    parameterize_method: EnumProperty(
        name="Method",
        description="How the sphere map is computed",
        items=PARAMETERIZE_METHODS,
        default="trsp",
    )
    add_sphere_key: BoolProperty(
        name="Sphere Shape Key",
        description="Add the shape key 'OW Sphere' so the mesh can be morphed onto its sphere map to inspect it",
        default=True,
    )
    image_size: EnumProperty(
        name="Size", description="Side of the square geometry image, 2^k + 1 pixels",
        items=IMAGE_SIZES, default="257",
    )
    add_preview: BoolProperty(
        name="Preview Image",
        description="Also write a 0–1 scaled preview of the geometry image for the Image Editor",
        default=True,
    )
    add_normals: BoolProperty(
        name="Normal Image",
        description="Also write the remeshed surface's normals as a 0–1 normal-map image",
        default=False,
    )
    add_remesh: BoolProperty(
        name="Remeshed Object",
        description="Also create the closed regular mesh the geometry image describes",
        default=False,
    )
    compress_keep: StringProperty(
        name="Layers (%)", default="2,5,10,20",
        description="Kept percentage of wavelet coefficients per layer, comma-separated, increasing",
    )
    compress_wavelet: EnumProperty(
        name="Wavelet", description="Mother wavelet of the 2D transform of the geometry image", items=WAVELETS,
        default="bior4.4",
    )
    compress_self_contained: BoolProperty(
        name="Self-Contained",
        description="Store connectivity and vertex positions so the stream decodes without this .blend",
        default=False,
    )
    deform_mode: EnumProperty(
        name="Mode", description="What drives the deformation", items=DEFORM_MODES, default="HANDLES",
    )
    deform_target_kind: EnumProperty(
        name="Target", description="Where the 'OW Handles' vertices go", items=DEFORM_TARGETS, default="SHAPE_KEY",
    )
    deform_target_name: StringProperty(
        name="Target Name", default="", description="The shape key or the object the handle targets come from",
    )
    deform_layers: IntProperty(
        name="Layers", default=5, min=1, max=256,
        description="Intermediate deformations written as OW Deform shape keys, at t = 1/K … 1",
    )
    sequence_source: EnumProperty(
        name="Source", description="What the layers of the sequence are", items=SEQUENCE_SOURCES,
        default="SHAPE_KEYS",
    )
    sequence_mode: EnumProperty(
        name="Mode", description="How layers are predicted", items=SEQUENCE_MODES, default="inter",
    )
    sequence_psnr: FloatProperty(
        name="PSNR (dB)", default=60.0, min=20.0, max=80.0,
        description="Quality the decoded sequence must reach, pooled over every layer",
    )


classes = (OCTAWAVE_PG_object_state, OCTAWAVE_PG_settings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.octawave = PointerProperty(type=OCTAWAVE_PG_object_state)
    bpy.types.Scene.octawave = PointerProperty(type=OCTAWAVE_PG_settings)


def unregister():
    del bpy.types.Scene.octawave
    del bpy.types.Object.octawave
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
