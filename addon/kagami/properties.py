# The add-on's settings: per scene (footage, body size, solve range) and per bone (the link's
# cylinder radii the artist fits). Registered by register(), removed by unregister().
import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from .blender import body as body_module
from .core import dress as dress_core


# Shared with the Create Body operator's own height and mass, so the scene's values always fit it.
BODY_HEIGHT_RANGE = {"default": 1.75, "min": 0.5, "max": 2.5, "unit": "LENGTH"}
BODY_MASS_RANGE = {"default": 70.0, "min": 10.0, "max": 250.0}


def _light_changed(_self, context):
    """The Kagami key light and world follow the panel's light settings once they exist."""
    from .blender import lighting

    scene = context.scene
    if scene is not None and (
        scene.objects.get(lighting.KEY_LIGHT) is not None
        or (scene.world and scene.world.name.startswith(lighting.WORLD))
    ):
        lighting.apply(scene, key_light=False)


def _is_kagami_rig(_self, obj):
    return body_module.is_kagami_rig(obj)


def _radius_changed(bone, context):
    from .blender import overlay

    rig = bone.id_data
    for obj in context.scene.objects if context.scene else []:
        if obj.type == "ARMATURE" and obj.data == rig:
            overlay.update_for_bone(obj, bone.name)


class KagamiSceneSettings(bpy.types.PropertyGroup):
    footage_path: StringProperty(
        name="Footage",
        description="The imported movie, or the image-sequence pattern, the solver reads",
        subtype="FILE_PATH",
    )
    footage_clip: PointerProperty(
        name="Clip", type=bpy.types.MovieClip, description="The footage as a Blender movie clip"
    )
    footage_source: StringProperty(
        name="Footage Source",
        description="The original movie when the footage is its constant-rate copy (variable-rate video)",
        subtype="FILE_PATH",
    )
    footage_frames: IntProperty(
        name="Footage Frames",
        description="The number of images the footage decodes to, found when it was imported (0: not known); "
        "a solve checks the footage still holds that many",
        default=0,
        min=0,
    )
    footage_conform_rate: FloatProperty(
        name="Conformed Rate",
        description="The frame rate of the constant-rate copy the footage is (0: the footage is the original)",
        default=0.0,
        min=0.0,
    )
    footage_first_frame: IntProperty(
        name="First Frame",
        description="Scene frame showing the footage's first image",
        default=1,
        min=0,
    )
    camera_keep_focal: BoolProperty(
        name="Keep Focal Length",
        description="Camera from Person keeps the scene camera's focal length (when it is known, "
        "e.g. from the lens) and finds only its pitch, roll and height",
        default=False,
    )
    body_height: FloatProperty(
        name="Height",
        description="Standing height of the person, for a new body rig",
        **BODY_HEIGHT_RANGE,
    )
    body_mass: FloatProperty(
        name="Mass",
        description="Body mass of the person in kilograms, for a new body rig",
        **BODY_MASS_RANGE,
    )
    rig: PointerProperty(
        name="Rig",
        type=bpy.types.Object,
        poll=_is_kagami_rig,
        description="The Kagami body rig to solve (empty: the active object)",
    )
    use_sub_range: BoolProperty(
        name="Sub-range",
        description="Solve only the frames from Start to End instead of the scene's whole range",
        default=False,
    )
    solve_mode: EnumProperty(
        name="Mode",
        description="Solver configuration, written as the shot's solver mode (docs/solver.md)",
        items=(
            (
                "default",
                "Kagami",
                "Kagami's best configuration on the benchmark: point tracks and "
                "frame-to-frame motion from optical flow, keyframe appearance anchor, free knots "
                "between keys",
            ),
            (
                "paper",
                "Paper",
                "The paper's configuration: eq. 10 tangents, keyframes as the only "
                "knots, brightness constancy and joint torques only",
            ),
        ),
        default="default",
    )
    solve_clean_plate: BoolProperty(
        name="Clean Plate",
        description="Nothing but the person moves in the footage: also fit the person's silhouette "
        "against the background (the solver's silhouette term; hurts when others pass in front)",
        default=False,
    )
    solve_second_pass: BoolProperty(
        name="Second Pass",
        description="Track the points a second time, starting from the motion found so far "
        "(the solver's retrack setting): slower; better on some clips and worse on others, "
        "no better on average since the tracks keep fast limbs (docs/solver.md)",
        default=False,
    )
    solve_landmarks: BoolProperty(
        name="Body Landmarks",
        description="Also pull the limbs towards the body landmarks the network finds in every frame "
        "(the solver's landmark term; runs the landmark pass once, kept beside the scene): level "
        "with the solve without it on the rendered benchmark, for footage where the flow loses "
        "the limbs (docs/solver.md)",
        default=False,
    )
    dress_garment: EnumProperty(
        name="Garment",
        description="What the person wears (CC0 MakeHuman garments, fitted to the body rig)",
        items=[(k, label, f"{label} ({stem})") for k, (stem, label) in dress_core.GARMENTS.items()]
        + [("NONE", "None", "No garment")],
        default="suit",
    )
    dress_hair: EnumProperty(
        name="Hair",
        description="Hairstyle of hair cards on the head (CC0 MakeHuman), simulated with the motion",
        items=[(k, label, f"{label} hair cards ({k})") for k, label in dress_core.HAIRS.items()]
        + [("NONE", "None", "No hair cards")],
        default="short02",
    )
    dress_top_colour: FloatVectorProperty(
        name="Top",
        description="Colour of the garment's upper piece (jacket, shirt, blouse)",
        subtype="COLOR",
        size=3,
        min=0.0,
        max=1.0,
        default=dress_core.DEFAULT_TOP,
    )
    dress_bottom_colour: FloatVectorProperty(
        name="Bottom",
        description="Colour of the garment's lower piece (trousers, skirt)",
        subtype="COLOR",
        size=3,
        min=0.0,
        max=1.0,
        default=dress_core.DEFAULT_BOTTOM,
    )
    dress_seed: IntProperty(name="Hair Colour Seed", description="Picks the hair cards' colour", default=3, min=0)
    dress_hair_own_colour: BoolProperty(
        name="Hair Colour",
        description="Give the hair cards the colour below (off: the seed picks it)",
        default=False,
    )
    dress_hair_colour: FloatVectorProperty(
        name="Hair",
        description="Colour of the hair cards",
        subtype="COLOR",
        size=3,
        min=0.0,
        max=1.0,
        default=(0.22, 0.13, 0.07),
    )
    light_source: EnumProperty(
        name="Light",
        description="Where the composite's key light and ambient come from",
        items=[
            (
                "ESTIMATED",
                "Estimated",
                "Set Up Composite estimates them from the footage (the person's shading on the dressed body)",
            ),
            ("MANUAL", "Manual", "As set below (Estimate Light fills them in)"),
        ],
        default="ESTIMATED",
    )
    light_direction: FloatVectorProperty(
        name="Direction",
        description="Direction towards the key light (a sun), world axes",
        subtype="DIRECTION",
        size=3,
        default=(-0.35, -0.5, 0.79),
        update=_light_changed,
    )
    light_strength: FloatProperty(
        name="Strength",
        description="The key light's irradiance (a sun's strength, W/m²)",
        default=3.0,
        min=0.0,
        soft_max=20.0,
        update=_light_changed,
    )
    light_colour: FloatVectorProperty(
        name="Colour",
        description="The key light's colour",
        subtype="COLOR",
        size=3,
        min=0.0,
        max=1.0,
        default=(1.0, 1.0, 1.0),
        update=_light_changed,
    )
    light_ambient: FloatVectorProperty(
        name="Ambient",
        description="The world's light all around (its colour times strength)",
        subtype="COLOR",
        size=3,
        min=0.0,
        soft_max=1.0,
        max=100.0,
        default=(0.44, 0.48, 0.544),
        update=_light_changed,
    )
    composite_samples: IntProperty(
        name="Samples",
        description="Cycles samples per pixel of the composite (without the denoiser more is smoother)",
        default=32,
        min=1,
        max=4096,
    )
    composite_denoise: BoolProperty(
        name="Denoise",
        description="OpenImageDenoise on the render, where this Blender has it (blender.org's builds; not "
        "Debian's 3.4), so the grain added is the footage's noise rather than noise over the render's own",
        default=True,
    )
    composite_erase: BoolProperty(
        name="Erase Own Clothes",
        description="Paint the footage's clean background (the median of its frames) where the person's own body "
        "and clothes show outside the new garment and the bare skin kept (a still camera only)",
        default=True,
    )
    composite_shadows: BoolProperty(
        name="Shadows on Floor",
        description="A shadow catcher on the floor: the garment's and hair's shadows darken the footage",
        default=True,
    )
    composite_shutter: FloatProperty(
        name="Shutter",
        description="Motion blur over this share of a frame (0.5: a 180° shutter, as most video; 0: none)",
        default=0.5,
        min=0.0,
        max=1.0,
    )
    composite_grain: FloatProperty(
        name="Grain",
        description="Grain: the render's noise brought up to this multiple of the footage's noise level (0: none; "
        "a render already as noisy gets none)",
        default=1.0,
        min=0.0,
        max=4.0,
    )
    solve_start: IntProperty(name="Start", description="First frame to solve", default=1, min=0)
    solve_end: IntProperty(name="End", description="Last frame to solve", default=120, min=0)


def register_properties():
    bpy.types.Scene.kagami = PointerProperty(type=KagamiSceneSettings)
    bpy.types.Bone.kagami_radius = FloatProperty(
        name="Radius at Joint",
        description="Radius of this link's cylinder at its joint, as the solver models the body",
        default=0.05,
        min=0.001,
        max=1.0,
        unit="LENGTH",
        update=_radius_changed,
    )
    bpy.types.Bone.kagami_radius_tip = FloatProperty(
        name="Radius at Tip",
        description="Radius of this link's cylinder at its far end",
        default=0.05,
        min=0.001,
        max=1.0,
        unit="LENGTH",
        update=_radius_changed,
    )


def unregister_properties():
    del bpy.types.Bone.kagami_radius_tip
    del bpy.types.Bone.kagami_radius
    del bpy.types.Scene.kagami


classes = (KagamiSceneSettings,)
