# What differs between the Blender versions Kagami supports (3.4 to 5.x), behind small helpers,
# so the rest of the add-on names one API. Each helper says which versions take which branch.
#   - actions: 4.4 made actions layered (slots, layers, strips, channel bags); 5.0 removed the
#     legacy Action.fcurves / groups / id_root that 4.4-4.5 still proxied to the first slot;
#   - the compositor: 5.0 replaced scene.node_tree (with a Composite node) by a compositor node
#     group in scene.compositing_node_group, whose Group Output takes the image;
#   - the Principled BSDF: 4.0 renamed inputs ("Sheen" is "Sheen Weight");
#   - output settings: 5.0 added image_settings.media_type, set before a movie file format;
#   - use_nodes on materials, worlds and scenes is implied (and deprecated) from 5.0;
#   - EEVEE Next (4.2) replaced blend_method / shadow_method by surface_render_method.
#   - the compositor's own Mix, Math and Texture nodes are gone in 5.0: the shared Mix, Math and
#     White Noise nodes stand in, and some node settings became input sockets (new_mix_node,
#     new_math_node, new_noise_nodes, set_node_setting, set_blur_size, object_index_output).
import bpy

MIN_VERSION = (3, 4, 0)
NEWEST_TESTED = (5, 3)  # the newest major.minor whose test suites pass; see docs/blender-versions.md
LAYERED_ACTIONS = hasattr(bpy.types, "ActionSlot")  # 4.4+
COMPOSITOR_NODE_GROUP = "compositing_node_group" in bpy.types.Scene.bl_rna.properties  # 5.0+
NODES_IMPLIED = bpy.app.version >= (5, 0, 0)
# 3.4-4.5 compositors have Mix (RGB), Math and Texture nodes of their own; 5.0 removed them for
# the Mix, Math and White Noise nodes shared with shaders.
LEGACY_COMPOSITOR_NODES = hasattr(bpy.types, "CompositorNodeMixRGB")


def has_denoiser():
    """Whether this Blender's Cycles has OpenImageDenoise: blender.org's builds and the bpy
    module do; Debian's 3.4 does not (a render with the denoiser on fails there)."""
    try:
        import _cycles
    except ImportError:
        return False
    return bool(getattr(_cycles, "with_openimagedenoise", False))


def _version_text(version):
    return ".".join(str(v) for v in version)


def version_problem(version=None):
    """One line when this Blender is too old (the add-on cannot run) or newer than any tested
    (it may run), with which it is; None for a tested version."""
    version = tuple(version or bpy.app.version)
    if version < MIN_VERSION:
        return f"Kagami needs Blender {_version_text(MIN_VERSION)} or newer; this is Blender {_version_text(version)}"
    if version[:2] > NEWEST_TESTED:
        return (
            f"Kagami is tested with Blender {_version_text(MIN_VERSION[:2])} to {_version_text(NEWEST_TESTED)}; "
            f"this is Blender {_version_text(version)}, newer: report what fails"
        )
    return None


def too_old(version=None):
    return tuple(version or bpy.app.version) < MIN_VERSION


# --- actions and F-curves ---------------------------------------------------------------------


def _channelbag(action, create=False):
    """4.4+: the channel bag of the action's first slot (created with its layer and strip when
    `create`); None when the action has none."""
    if not action.slots:
        if not create:
            return None
        action.slots.new(id_type="OBJECT", name=action.name)
    slot = action.slots[0]
    if not action.layers:
        if not create:
            return None
        action.layers.new("Layer")
    layer = action.layers[0]
    if not layer.strips:
        if not create:
            return None
        layer.strips.new(type="KEYFRAME")
    strip = layer.strips[0]
    bag = strip.channelbag(slot)
    if bag is None and create:
        bag = strip.channelbags.new(slot)
    return bag


def fcurves(action):
    """The action's F-curves (a collection with find(); empty when it has none yet)."""
    if not LAYERED_ACTIONS:
        return action.fcurves
    bag = _channelbag(action)
    return bag.fcurves if bag is not None else ()


def find_fcurve(action, data_path, index=0):
    """The F-curve of `data_path`[index], or None."""
    curves = fcurves(action)
    return curves.find(data_path, index=index) if len(curves) else None


def new_fcurve(action, data_path, index, group):
    """A new F-curve in the action, in the channel group `group` (created when missing)."""
    if not LAYERED_ACTIONS:
        return action.fcurves.new(data_path, index=index, action_group=group)
    bag = _channelbag(action, create=True)
    fc = bag.fcurves.new(data_path, index=index)
    if group:
        fc.group = bag.groups.get(group) or bag.groups.new(group)
    return fc


def new_object_action(name):
    """A new, empty action meant for an object (3.4-4.3: id_root; 4.4+: its one object slot)."""
    action = bpy.data.actions.new(name)
    if LAYERED_ACTIONS:
        action.slots.new(id_type="OBJECT", name=name)
    else:
        action.id_root = "OBJECT"
    return action


def assign_action(obj, action):
    """Show `action` on the object; 4.4+ also picks the slot the object animates through (the
    assignment alone leaves it empty for a slot named after another object)."""
    if obj.animation_data is None:
        obj.animation_data_create()
    ad = obj.animation_data
    ad.action = action
    if LAYERED_ACTIONS and action is not None and ad.action_slot is None:
        slots = list(ad.action_suitable_slots) or [s for s in action.slots if s.target_id_type == "OBJECT"]
        if slots:
            ad.action_slot = slots[0]


# --- the compositor ---------------------------------------------------------------------------


def compositor_tree(scene, create=True):
    """The scene's compositor node tree (3.4-4.5: scene.node_tree with use_nodes on; 5.0+: the
    node group in scene.compositing_node_group, made when missing)."""
    if not COMPOSITOR_NODE_GROUP:
        if create:
            scene.use_nodes = True
        return scene.node_tree
    tree = scene.compositing_node_group
    if tree is None and create:
        tree = bpy.data.node_groups.new(f"{scene.name} Compositing", "CompositorNodeTree")
        scene.compositing_node_group = tree
    return tree


def compositing(scene):
    """Whether the scene composites through nodes when it renders."""
    if COMPOSITOR_NODE_GROUP:
        return scene.compositing_node_group is not None
    return scene.use_nodes


def compositor_output(tree):
    """The socket whose image the render writes: the Composite node's (3.4-4.5) or the Group
    Output's "Image" (5.0+), each made when missing."""
    if not COMPOSITOR_NODE_GROUP:
        comp = next((n for n in tree.nodes if n.type == "COMPOSITE"), None) or tree.nodes.new("CompositorNodeComposite")
        return comp.inputs["Image"]
    if not any(i.item_type == "SOCKET" and i.in_out == "OUTPUT" for i in tree.interface.items_tree):
        tree.interface.new_socket(name="Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    out = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None) or tree.nodes.new("NodeGroupOutput")
    return out.inputs[0]


def alpha_over(tree):
    """A new Alpha Over node taking premultiplied foreground (Cycles' film) as it is; returns
    (node, background input, foreground input)."""
    over = tree.nodes.new("CompositorNodeAlphaOver")
    if COMPOSITOR_NODE_GROUP:
        over.inputs["Straight Alpha"].default_value = False
        return over, over.inputs["Background"], over.inputs["Foreground"]
    over.use_premultiply = False
    over.premul = 0.0
    return over, over.inputs[1], over.inputs[2]


# Node settings that 5.0 made input sockets: (the socket, its value from the setting's), or None
# where 5.0's default is the setting Kagami uses (Dilate/Erode's Steps, Blur's Gaussian).
NODE_SETTING_SOCKETS = {
    "mode": (None, None),
    "filter_type": (None, None),
    "distance": ("Size", int),
    "index": ("Index", int),
}


def set_node_setting(node, name, value):
    """A compositor node's setting: its property (3.4-4.5) or, where 5.0 made it an input socket
    (NODE_SETTING_SOCKETS), that socket's value."""
    if name in NODE_SETTING_SOCKETS and not hasattr(node, name):
        socket, convert = NODE_SETTING_SOCKETS[name]
        if socket is not None:
            node.inputs[socket].default_value = convert(value)
    else:
        setattr(node, name, value)


def set_blur_size(node, size):
    """A Blur node's size in pixels, both axes (5.0+: the vector socket Size)."""
    if hasattr(node, "size_x"):
        node.size_x = node.size_y = size
    else:
        node.inputs["Size"].default_value = (float(size), float(size))


def new_math_node(tree, operation):
    """A compositor Math node (5.0+: the Math node shared with shaders)."""
    node = tree.nodes.new("CompositorNodeMath" if LEGACY_COMPOSITOR_NODES else "ShaderNodeMath")
    node.operation = operation
    return node


def new_mix_node(tree, blend):
    """A compositor colour Mix node blending by `blend` (5.0+: the Mix node shared with shaders,
    on colours); its sockets by mix_sockets()."""
    if LEGACY_COMPOSITOR_NODES:
        node = tree.nodes.new("CompositorNodeMixRGB")
    else:
        node = tree.nodes.new("ShaderNodeMix")
        node.data_type = "RGBA"
    node.blend_type = blend
    return node


def mix_sockets(node):
    """(factor, A, B, result) of a compositor Mix node: the compositor's MixRGB (3.4-4.5) or, from
    5.0, the Mix node shared with shaders (its colour sockets)."""
    if node.bl_idname == "CompositorNodeMixRGB":
        return node.inputs[0], node.inputs[1], node.inputs[2], node.outputs["Image"]

    def by(sockets, identifier):
        return next(s for s in sockets if s.identifier == identifier)

    return (
        by(node.inputs, "Factor_Float"),
        by(node.inputs, "A_Color"),
        by(node.inputs, "B_Color"),
        by(node.outputs, "Result_Color"),
    )


def object_index_output(layers):
    """A Render Layers node's object index pass (5.0+ names it in full)."""
    return layers.outputs["IndexOB" if "IndexOB" in layers.outputs else "Object Index"]


def new_noise_nodes(tree, image, texture_name):
    """Nodes giving a new random value per pixel and frame over `image`'s pixels: (the nodes made,
    the value socket, its mean, its standard deviation). 3.4-4.5: a Noise texture (bpy.data
    texture `texture_name`), each value the product of three random whole numbers 0-3 over 27;
    5.0+: White Noise of the pixel's coordinates and the frame, uniform in 0-1."""
    if LEGACY_COMPOSITOR_NODES:
        tex = bpy.data.textures.get(texture_name) or bpy.data.textures.new(texture_name, "NOISE")
        node = tree.nodes.new("CompositorNodeTexture")
        node.texture = tex
        mean = 1.5**3 / 27
        return [node], node.outputs["Value"], mean, (3.5**3 / 729 - mean**2) ** 0.5
    coords = tree.nodes.new("CompositorNodeImageCoordinates")
    tree.links.new(image, coords.inputs["Image"])
    frame = tree.nodes.new("CompositorNodeSceneTime")
    node = tree.nodes.new("ShaderNodeTexWhiteNoise")
    node.noise_dimensions = "4D"
    tree.links.new(coords.outputs["Pixel"], node.inputs["Vector"])
    tree.links.new(frame.outputs["Frame"], node.inputs["W"])
    return [node, coords, frame], node.outputs["Value"], 0.5, 12**-0.5


def set_shadow_catcher(obj, value=True):
    """Make an object a Cycles shadow catcher (3.0+: Object.is_shadow_catcher; before, the
    Cycles object settings' is_shadow_catcher)."""
    if "is_shadow_catcher" in obj.bl_rna.properties:
        obj.is_shadow_catcher = value
    else:
        obj.cycles.is_shadow_catcher = value


def set_ray_visibility(obj, **rays):
    """Which Cycles rays see an object: set_ray_visibility(obj, diffuse=False, shadow=False)
    (3.0+: Object.visible_<ray>; before, the object's cycles_visibility.<ray>)."""
    for ray, value in rays.items():
        if f"visible_{ray}" in obj.bl_rna.properties:
            setattr(obj, f"visible_{ray}", value)
        else:
            setattr(obj.cycles_visibility, ray, value)


# --- materials and node-based data ------------------------------------------------------------

# Principled BSDF inputs by their 3.x names, with what 4.0 calls them.
PRINCIPLED_RENAMED = {
    "Sheen": "Sheen Weight",
    "Subsurface": "Subsurface Weight",
    "Specular": "Specular IOR Level",
    "Transmission": "Transmission Weight",
    "Clearcoat": "Coat Weight",
    "Emission": "Emission Color",
}


def principled_input(bsdf, name):
    """The Principled BSDF's input `name` (a 3.x name), under whichever name this version has."""
    inputs = bsdf.inputs
    if name in inputs:
        return inputs[name]
    return inputs[PRINCIPLED_RENAMED.get(name, name)]


def use_nodes(idblock):
    """Give a material or world its node tree (implied, and use_nodes deprecated, from 5.0)."""
    if not NODES_IMPLIED or idblock.node_tree is None:
        idblock.use_nodes = True
    return idblock.node_tree


# --- output settings --------------------------------------------------------------------------


def file_format(settings):
    """(media type or None, file format) of image settings, to restore with set_file_format."""
    return (getattr(settings, "media_type", None), settings.file_format)


def set_file_format(settings, fmt):
    """Set image settings' file format ("PNG", "FFMPEG", ...), or a file_format() pair; 5.0+
    first sets the media type the format belongs to."""
    media, fmt = fmt if isinstance(fmt, tuple) else (None, fmt)
    if hasattr(settings, "media_type"):
        settings.media_type = media or ("VIDEO" if fmt == "FFMPEG" else "IMAGE")
    settings.file_format = fmt


# Annotations (the Annotate tool's strokes): the legacy grease-pencil data in 3.4-4.5
# (bpy.data.grease_pencils, scene.grease_pencil), their own Annotation type from 5.0
# (bpy.data.annotations, scene.annotation); layers, frames, strokes and points the same.
def scene_annotation(scene):
    return scene.annotation if hasattr(scene, "annotation") else scene.grease_pencil


def new_scene_annotation(scene, name="Annotations"):
    data = (bpy.data.annotations if hasattr(bpy.data, "annotations") else bpy.data.grease_pencils).new(name)
    if hasattr(scene, "annotation"):
        scene.annotation = data
    else:
        scene.grease_pencil = data
    return data


def annotation_layer_hidden(layer):
    return bool(getattr(layer, "annotation_hide", getattr(layer, "hide", False)))


# --- EEVEE's transparency ---------------------------------------------------------------------

# An RNA property, not a Python attribute of the class: looked up in the type's properties.
EEVEE_NEXT = "surface_render_method" in bpy.types.Material.bl_rna.properties  # 4.2+


def alpha_cards(material):
    """See-through cards (hair) in EEVEE: 3.4-4.1 alpha-hashed surface and shadow (blend_method,
    shadow_method); 4.2+ (EEVEE Next) the dithered render method with transparent shadows.
    Cycles needs nothing: it traces through the material's alpha. Back faces stay drawn."""
    if EEVEE_NEXT:
        material.surface_render_method = "DITHERED"
        material.use_transparent_shadow = True
    else:
        material.blend_method = "HASHED"
        material.shadow_method = "HASHED"
    material.use_backface_culling = False
