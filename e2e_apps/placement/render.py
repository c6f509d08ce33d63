"""Top-down previews: each instance's sprite, rotated and scaled, composited with alpha over a
background, in linear light.

A sprite covers its instance's footprint (diameter = the instance's scale, in region units). To keep
10⁴ instances fast, sprites are resampled once per (type, pixel size, rotation step): 64 rotation
steps of 5.6° and whole-pixel sizes, then stamped with premultiplied-alpha "over". Instances are
drawn from low to high (height, then size), so tall and large objects end up on top.
"""
import math

import numpy as np

ROTATION_STEPS = 64
GROUND = (0.16, 0.20, 0.09)  # linear RGB of the default background (a dry-grass green)


def _premultiplied(sprite):
    """Premultiplied RGBA, padded with transparent pixels to a centred square."""
    rgb, a = sprite[..., :3], sprite[..., 3:]
    rows, cols = a.shape[:2]
    side = max(rows, cols)
    out = np.zeros((side, side, 4), np.float32)
    top, left = (side - rows) // 2, (side - cols) // 2
    out[top:top + rows, left:left + cols] = np.concatenate([rgb * a, a], -1)
    return out


class _Stamps:
    """Premultiplied RGBA stamps of a sprite by (pixel size, rotation step), made on demand from a
    mip chain (each level half the previous, anti-aliased once): rotate the level at about twice
    the target size, then resample bilinearly."""

    def __init__(self, sprite):
        from skimage import transform

        level = _premultiplied(np.asarray(sprite, np.float32))
        self.levels = [level]
        while level.shape[0] >= 8:
            level = transform.rescale(level, 0.5, order=1, anti_aliasing=True, channel_axis=-1,
                                      preserve_range=True).astype(np.float32)
            self.levels.append(level)
        self.cache = {}

    def get(self, size, step):
        from scipy import ndimage

        key = (size, step)
        if key not in self.cache:
            src = next((lv for lv in reversed(self.levels) if lv.shape[0] >= 2 * size), self.levels[0])
            theta = 2 * math.pi * step / ROTATION_STEPS
            c, s = math.cos(theta), math.sin(theta)
            side = max(1, math.ceil(size * (abs(c) + abs(s)) - 1e-9))
            zoom = src.shape[0] / size
            # output (row, col) -> source (row, col): rotate counter-clockwise as seen (rows point down)
            m = zoom * np.array([[c, s], [-s, c]])
            centre_out, centre_in = (side - 1) / 2, (src.shape[0] - 1) / 2
            offset = centre_in - m @ np.array([centre_out, centre_out])
            img = np.stack([ndimage.affine_transform(src[..., k], m, offset, output_shape=(side, side), order=1)
                            for k in range(4)], -1)
            self.cache[key] = np.clip(img, 0, 1).astype(np.float32)
        return self.cache[key]


def render(placement, size=1024, background=None):
    """Composite a placement seen from above.

    Parameters
    ----------
    placement : Placement
    size : int, pixels of the longer side of the region
    background : None, RGB triple, or array ``(rows, cols)`` / ``(rows, cols, 3)`` in linear light
        (resampled to the preview); default the placement's own (terrain hillshade, mask) or a
        plain ground colour.

    Returns
    -------
    ndarray float32 ``(rows, cols, 3)``, linear RGB, row 0 at the far edge (``y`` maximal).
    """
    x0, y0, x1, y1 = placement.bounds
    width, height = x1 - x0, y1 - y0
    ppu = size / max(width, height)  # pixels per region unit
    cols, rows = max(1, round(width * ppu)), max(1, round(height * ppu))
    canvas = _background(placement if background is None else background, rows, cols)
    order = np.lexsort((placement.scales, placement.positions[:, 2]))
    stamps = [_Stamps(obj.preview_sprite()) for obj in placement.objects]
    px = np.maximum(1, np.round(placement.scales * ppu)).astype(int)
    steps = np.round(np.mod(placement.rotations, 2 * math.pi) / (2 * math.pi) * ROTATION_STEPS).astype(int) \
        % ROTATION_STEPS
    cx = (placement.positions[:, 0] - x0) * ppu
    cy = (y1 - placement.positions[:, 1]) * ppu
    for i in order:
        stamp = stamps[placement.object_ids[i]].get(int(px[i]), int(steps[i]))
        h, w = stamp.shape[:2]
        top, left = int(round(cy[i] - h / 2)), int(round(cx[i] - w / 2))
        r0, c0 = max(top, 0), max(left, 0)
        r1, c1 = min(top + h, rows), min(left + w, cols)
        if r0 >= r1 or c0 >= c1:
            continue
        s = stamp[r0 - top:r1 - top, c0 - left:c1 - left]
        region = canvas[r0:r1, c0:c1]
        region *= 1 - s[..., 3:]
        region += s[..., :3]
    return canvas


def _background(source, rows, cols):
    from skimage import transform

    if hasattr(source, "background"):
        source = source.background() if callable(source.background) else source.background
    if source is None:
        source = GROUND
    arr = np.asarray(source, np.float32)
    if arr.ndim == 1:
        return np.broadcast_to(arr[:3], (rows, cols, 3)).copy()
    if arr.ndim == 2:
        arr = arr[..., None]
    arr = transform.resize(arr, (rows, cols), order=1, preserve_range=True, anti_aliasing=True)
    if arr.shape[-1] == 1:
        arr = np.repeat(arr, 3, -1)
    return np.ascontiguousarray(arr[..., :3], dtype=np.float32)
