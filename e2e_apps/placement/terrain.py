"""Placement on a terrain mesh by heightfield lift.

The mesh is read as glTF has it, ``+y`` up. Its plane coordinates are ``(x, -z)`` (seen from above,
``x`` right and ``-z`` up the page, the same right-handed frame as a flat region) and its height is
``y``. Points are laid out in the footprint's bounding rectangle exactly as for a flat region,
points outside the footprint are dropped (as with a mask), and each point is lifted to the surface
by linear interpolation on the triangle below it. The density is therefore uniform per unit of
*projected* area: a 45° slope gets 1/√2 as many objects per unit of surface area as flat ground,
which is what vegetation and rock scatter in art pipelines usually want, and objects stay upright.

The mesh must be a heightfield: every triangle faces up (the ``y`` component of its normal above
0.02), so that no two triangles overlap seen from above. Point location uses matplotlib's
trapezoid-map triangle finder, in O(log T) per point.
"""
import numpy as np

from ..errors import InputError
from .objects import check_manifold, check_vertices

MIN_UP = 0.02  # smallest y component of a face normal: steeper faces are walls, not a heightfield


class Heightfield:
    """A triangle mesh seen from above: footprint test, height and a shaded background.

    Parameters
    ----------
    mesh : trimesh.Trimesh, ``+y`` up
    what : str, the name used in error messages
    """

    def __init__(self, mesh, what="mesh"):
        check_vertices(mesh, what)
        mesh = mesh.copy()
        mesh.merge_vertices()
        check_manifold(mesh, what)
        mesh.remove_unreferenced_vertices()
        up = mesh.face_normals[:, 1]
        area = mesh.area_faces
        if np.sum(area * up) < 0:  # consistently wound downwards: flip
            mesh.invert()
            up = mesh.face_normals[:, 1]
        steep = (up <= MIN_UP) & (area > 1e-12 * area.max())
        if steep.any():
            raise InputError(f"{what}: not a heightfield over the x-z plane ({int(steep.sum())} of {len(up)} "
                             f"triangles face sideways or down); give a +y-up terrain without overhangs or walls")
        keep = area > 1e-12 * area.max()
        v = mesh.vertices
        self.xy = np.stack([v[:, 0], -v[:, 2]], -1)
        self.z = v[:, 1].copy()
        from matplotlib import tri as mtri  # only when a terrain is used
        try:
            self._tri = mtri.Triangulation(self.xy[:, 0], self.xy[:, 1], mesh.faces[keep])
            self._finder = self._tri.get_trifinder()
        except (ValueError, RuntimeError) as exc:
            raise InputError(f"{what}: its triangles overlap seen from above ({exc}); give a heightfield "
                             f"terrain") from None
        self._interp = mtri.LinearTriInterpolator(self._tri, self.z, trifinder=self._finder)
        lo, hi = self.xy.min(0), self.xy.max(0)
        if not np.all(hi - lo > 0):
            raise InputError(f"{what}: its footprint has zero area seen from above")
        self.origin, self.size = lo, hi - lo
        self.fill = float(area[keep] @ np.abs(up[keep])) / float(np.prod(self.size))

    def inside(self, xy):
        """``(n,)`` bool: whether plane points ``(n, 2)`` lie over the mesh."""
        return self._finder(xy[:, 0], xy[:, 1]) >= 0

    def height(self, xy):
        """``(n,)`` surface height under plane points ``(n, 2)`` (NaN outside the footprint)."""
        return np.ma.filled(self._interp(xy[:, 0], xy[:, 1]).astype(np.float64), np.nan)

    def shaded(self, rows, cols):
        """A hillshade ``(rows, cols)`` in ``[0, 1]`` of the bounding rectangle, seen from above
        (row 0 at the far edge), NaN outside the footprint. Gentle slopes are exaggerated (up to a
        95th-percentile slope of 1.5) so that the relief shows."""
        x = self.origin[0] + (np.arange(cols) + 0.5) / cols * self.size[0]
        y = self.origin[1] + self.size[1] - (np.arange(rows) + 0.5) / rows * self.size[1]
        gx, gy = np.meshgrid(x, y)
        h = self.height(np.stack([gx.ravel(), gy.ravel()], -1)).reshape(rows, cols)
        dy, dx = np.gradient(np.nan_to_num(h, nan=np.nanmean(h)), -self.size[1] / rows, self.size[0] / cols)
        slope = np.nanpercentile(np.hypot(dx, dy)[~np.isnan(h)], 95)
        boost = max(1.0, 1.5 / max(slope, 1e-9))  # exaggerate gentle relief so that it shows
        dx, dy = dx * boost, dy * boost
        light = np.array([-0.5, 0.5, 0.7]) / np.linalg.norm([-0.5, 0.5, 0.7])
        shade = (-dx * light[0] - dy * light[1] + light[2]) / np.sqrt(1 + dx * dx + dy * dy)
        return np.where(np.isnan(h), np.nan, np.clip(shade, 0, 1))
