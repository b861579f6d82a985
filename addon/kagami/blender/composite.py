# The composite (METHOD.md §5.3): Cycles renders the dressing over a transparent film, the
# body itself a holdout, so a body part in front of the garment cuts it away; the compositor lays
# that over the footage (Movie Clip node, the same clip the camera shows). Rendering the
# animation from the timeline then writes the composite.
import bpy

from . import compat, lighting, realism

NODE_PREFIX = "Kagami "
LIGHT_NAME = lighting.KEY_LIGHT
DEFAULT_OUTPUTS = ("", "/tmp/", "/tmp\\")  # Blender's own default output path


class CompositeError(ValueError):
    """What is missing to composite, in one line."""


def _footage_clip(scene):
    clip = scene.kagami.footage_clip
    if clip is None:
        raise CompositeError("No footage in the scene: import the footage first (Kagami > Footage)")
    return clip


def use_cycles_cpu(scene, samples, denoise=False):
    """Cycles on the CPU with few bounces, as every Kagami render is; with `denoise`, and where
    this Blender has it (compat.has_denoiser), OpenImageDenoise on the render. Returns whether
    the render is denoised."""
    scene.render.engine = "CYCLES"
    cy = scene.cycles
    cy.device = "CPU"
    cy.samples = samples
    denoise = bool(denoise) and compat.has_denoiser()
    cy.use_denoising = denoise
    if denoise:
        cy.denoiser = "OPENIMAGEDENOISE"
    cy.max_bounces = 4
    cy.transparent_max_bounces = max(cy.transparent_max_bounces, 32)  # hair cards stack many layers
    for layer in scene.view_layers:
        layer.cycles.denoising_store_passes = False
    scene.view_settings.view_transform = "Standard"
    return denoise


def grey_sky(scene, strength, name="Kagami World"):
    """A plain bluish-grey sky as the scene's world (its light; the film may hide it)."""
    world = bpy.data.worlds.new(name)
    bg = compat.use_nodes(world).nodes["Background"]
    bg.inputs["Color"].default_value = (0.55, 0.6, 0.68, 1.0)
    bg.inputs["Strength"].default_value = strength
    scene.world = world
    return world


def setup(context, samples=32, key_light=True, erase=True, shadows=True, shutter=0.5, grain=1.0, denoise=True):
    """Cycles on the CPU with a transparent film, and a compositor tree footage -> (realism:
    erase, shadows) -> Alpha Over (render on top) -> (grain) -> Composite. Kagami's nodes replace
    its earlier ones; other nodes stay. An output path still at Blender's default becomes an H.264
    movie beside the .blend. `erase`, `shadows`, `shutter` (frames; 0 no motion blur) and `grain`
    (times the footage's noise; 0 none) are realism.setup()'s; `denoise`: OpenImageDenoise on
    the render where this Blender has it, so the grain is the footage's noise rather than added
    to the render's own. Returns the Alpha Over node; the realism report is
    realism.last_report(scene) (with "denoised")."""
    scene = context.scene
    clip = _footage_clip(scene)
    if scene.camera is None:
        raise CompositeError("The scene has no camera: import the footage or the shot's camera first")
    denoised = use_cycles_cpu(scene, samples, denoise)
    scene.cycles.use_adaptive_sampling = True
    scene.render.film_transparent = True
    scene.render.use_compositing = True
    lighting.light_scene(context, key_light)  # the key light and world, from the footage or the panel

    tree = compat.compositor_tree(scene)
    for node in list(tree.nodes):
        if node.name.startswith(NODE_PREFIX):
            tree.nodes.remove(node)
    layers = next((n for n in tree.nodes if n.type == "R_LAYERS"), None) or tree.nodes.new("CompositorNodeRLayers")
    layers.layer = scene.view_layers[0].name
    composite_in = compat.compositor_output(tree)
    footage = tree.nodes.new("CompositorNodeMovieClip")
    footage.name = footage.label = NODE_PREFIX + "Footage"
    footage.clip = clip
    over, background, foreground = compat.alpha_over(tree)
    over.name = over.label = NODE_PREFIX + "Dressing over Footage"
    plate_side, finish, report = realism.setup(
        context,
        tree,
        footage.outputs["Image"],
        layers,
        erase=erase,
        shadows=shadows,
        shutter=shutter,
        grain=grain,
        render_denoised=denoised,
    )
    tree.links.new(plate_side, background)
    tree.links.new(layers.outputs["Image"], foreground)
    tree.links.new(finish(over.outputs["Image"]), composite_in)
    realism.store_report(scene, report)
    layers.location, footage.location = (-300, 200), (-300, -150)
    over.location, composite_in.node.location = (0, 0), (250, 0)
    if scene.render.filepath in DEFAULT_OUTPUTS:  # Blender's default: a movie beside the .blend instead
        movie_output(scene.render, "//kagami_composite_")
    return over


MOVIE_CONTAINERS = {".mp4": "MPEG4", ".mkv": "MKV", ".mov": "QUICKTIME"}  # ffmpeg.format, 3.4-5.x


def movie_output(render, filepath, container="MPEG4"):
    """Render the animation to an H.264 movie at `filepath` (a MOVIE_CONTAINERS value)."""
    render.filepath = filepath
    compat.set_file_format(render.image_settings, "FFMPEG")
    render.ffmpeg.format = container
    render.ffmpeg.codec = "H264"
    render.ffmpeg.constant_rate_factor = "HIGH"


def render_mask(scene, path):
    """Render the current frame's coverage (alpha) with one sample, without the compositor, and
    return it as a boolean array [height, width] (row 0 at the top), written to `path` (PNG)."""
    return realism.render_main_layer(scene, path, samples=1)[:, :, 3] > 0.5
