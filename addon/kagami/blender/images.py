# Reading a rendered image back: Blender's own loader, the pixels as numpy, the image removed again.
import bpy
import numpy as np


def load_pixels(path):
    """The image file's pixels as float32 [height, width, 4], row 0 at the top (Blender's row 0 is
    the bottom); the temporary image datablock is removed."""
    img = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = img.size
        px = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[::-1]
