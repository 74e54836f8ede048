"""The one interface of every occlusion back end, and the set-up they share. No bpy use.

core/bake/transfer.py traces rays through any object with the members of
:class:`Occluder` (the core cannot import this module: imports run core <- raytrace,
so it names the members in its docstring instead). The back ends are
raytrace/embree_occluder.py (fast), raytrace/bvhtree_occluder.py (Blender's BVHTree,
slow) and reference/brute_force_occluder.py (numpy, the obvious reference); each
derives from :class:`SceneOccluder`, which takes the frame from a TriangleScene.

Back ends that can also say *what* a ray hits (for the gather of diffuse bounces,
core/bake/bounces.py) add :meth:`Intersector.intersect`; Embree and the brute-force
reference do, the BVHTree back end does too (one Python call per ray).
"""

from typing import Protocol, runtime_checkable


@runtime_checkable
class Occluder(Protocol):
    """Answers "is this ray blocked?" for many rays at once, in a scaled frame.

    The frame is (x - centre) * to_unit: centred so that float32 keeps its precision far
    from the origin, and scaled by a power of two so that every float scales exactly and
    a bake is bit-identical at any scene size (raytrace/triangle_scene.py says why).
    """

    @property
    def name(self):
        """str

        The back end's name, as the bake report gives it ('embree', 'bvhtree', ...).
        """

    @property
    def centre(self):
        """(3,) float64

        Centre of the scene's bounding box, in world units.
        """

    @property
    def diagonal(self):
        """float

        Length of the bounding box's diagonal in world units: the scale of ray offsets.
        """

    @property
    def to_unit(self):
        """float

        A power of two that brings the diagonal into [0.5, 1) (1.0 for a scene of one point).
        """

    def occluded(self, origins, directions):
        """Whether each ray hits any triangle.

        Parameters
        ----------
        origins : (m, 3) float32
            Ray origins in the frame (x - centre) * to_unit. A strided view is allowed.
        directions : (m, 3) float32
            Ray directions (unit length; the frame's scale does not change them).

        Returns
        -------
        (m,) bool
            True where the ray from ``origins`` along ``directions`` hits a triangle at a
            distance > 0.
        """


class RayHits:
    """What each of m rays hit first.

    Attributes
    ----------
    triangle : (m,) int32, index into the scene's triangles, -1 where the ray hit nothing.
    u, v : (m,) float32, barycentric weights of the triangle's second and third vertex
        (the hit is (1 - u - v) a + u b + v c for triangle (a, b, c)); 0 where nothing was hit.
    back : (m,) bool, True where the ray hit the triangle's back: the side away from its
        winding normal (b - a) x (c - a), i.e. direction . normal > 0. False where nothing was hit.
    """

    def __init__(self, triangle, u, v, back):
        self.triangle, self.u, self.v, self.back = triangle, u, v, back


@runtime_checkable
class Intersector(Occluder, Protocol):
    """An :class:`Occluder` that also answers "which triangle, where, and from which side?"."""

    def intersect(self, origins, directions):
        """The first hit of each ray at a distance > 0.

        Parameters
        ----------
        origins, directions : (m, 3) float32, as for :meth:`Occluder.occluded`.

        Returns
        -------
        RayHits of m rays.
        """


class SceneOccluder:
    """The set-up every back end shares: the frame and geometry of one TriangleScene.

    Attributes
    ----------
    centre : (3,) float64, diagonal : float, to_unit : float
        The frame (see :class:`Occluder`), computed once in TriangleScene.
    vertices : (v, 3) float32
        The scene's vertices in that frame, (x - centre) * to_unit.
    triangles : (t, 3) int32
        Vertex indices.

    A subclass sets ``name`` and defines ``occluded`` (the rest of :class:`Occluder`).
    """

    def __init__(self, triangle_scene):
        self.centre = triangle_scene.centre
        self.diagonal = triangle_scene.diagonal
        self.to_unit = triangle_scene.to_unit
        self.vertices = triangle_scene.vertices
        self.triangles = triangle_scene.triangles
