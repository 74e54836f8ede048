"""A ray scene's frame without a ray structure: for a bake whose rays are traced elsewhere.

``bake --export-job`` and ``--cluster`` read the scene and ship its triangles to
workers (farm/), and ``apply-job`` writes rows traced by them: none of them traces
here, so none pays for a BVH build. Tracing with it is an error, not a silent result.
"""

from .occluder import SceneOccluder


class UntracedScene(SceneOccluder):
    """The scene's frame and geometry (SceneOccluder), for a bake whose rays others trace."""

    name = "none"

    def occluded(self, origins, directions):
        raise RuntimeError("this bake's rays are traced by workers (farm/), not here")
