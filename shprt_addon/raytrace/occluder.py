"""The one interface of every occlusion back end, and the set-up they share. No bpy use.

core/bake/transfer.py traces rays through any object with the members of
:class:`Occluder` (the core cannot import this module: imports run core <- raytrace,
so it names the members in its docstring instead). The back ends are
raytrace/embree_occluder.py (fast), raytrace/bvhtree_occluder.py (Blender's BVHTree,
slow) and reference/brute_force_occluder.py (numpy, the obvious reference); each
derives from :class:`SceneOccluder`, which takes the frame from a TriangleScene.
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
