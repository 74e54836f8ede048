"""What a texel bake computes besides the transfer settings: the UV map, the resolution, samples, margin. No bpy use."""

from dataclasses import dataclass

from .coverage import check_resolution, sample_offsets
from .dilation import check_dilation, default_dilation

#: The bake targets, defined once for the command line, the panel and the docs.
BAKE_TARGETS = (
    ("vertices", "Vertices", "Transfer per vertex (or per corner where normals split), in mesh attributes"),
    ("texels", "Texels", "Transfer per texel of a UV map, in images <object>_SHPRT_T0.. (normal maps apply)"),
)
BAKE_TARGET_NAMES = tuple(name for name, _, _ in BAKE_TARGETS)


def parse_resolution(text):
    """'W' or 'WxH' -> (W, H), or ValueError naming the setting."""
    parts = str(text).lower().split("x")
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise ValueError(f"--resolution must be W or WxH in texels, got {text!r}") from None
    if len(values) not in (1, 2):
        raise ValueError(f"--resolution must be W or WxH in texels, got {text!r}")
    width, height = values[0], values[-1]
    try:
        return check_resolution(width, height)
    except ValueError as error:
        raise ValueError(f"--resolution {text}: {error}") from None


@dataclass(frozen=True)
class TexelSettings:
    """uv : the UV map's name (None: the mesh's active UV map); width, height : texels;
    samples : points per texel that straddles triangles; dilate : margin texels (None: default_dilation)."""

    width: int = 1024
    height: int = 1024
    uv: str = None
    samples: int = 4
    dilate: int = None

    def __post_init__(self):
        check_resolution(self.width, self.height)
        sample_offsets(self.samples)
        if self.dilate is not None:
            check_dilation(self.dilate)

    @property
    def margin(self):
        return default_dilation(self.width, self.height) if self.dilate is None else int(self.dilate)
