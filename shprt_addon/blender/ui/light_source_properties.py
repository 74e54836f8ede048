"""One stored scene light source (``scene.shprt.light_sources[i]``): its coefficients, toggle and factor."""

import bpy

from ..scene.light_store import LIGHT_ROWS


def _resum(source, context):
    """Toggling a source or changing its factor re-sums the stored light (no projection, no bake)."""
    from ..scene.light_store import resum_light, stored_light
    scene = source.id_data
    resum_light(scene)
    light = stored_light(scene)
    if light is not None:
        from ..preview.material import update_preview_light
        update_preview_light(light)


class SHPRT_PG_light_source(bpy.types.PropertyGroup):
    """A scene light's SH coefficients (as projected from the baked group's centre), kept apart from the world's"""

    light_type: bpy.props.StringProperty(name="Type", description="SUN, POINT, SPOT or AREA", default="")
    enabled: bpy.props.BoolProperty(name="Enabled", description="Add this light to the stored total",
                                    default=True, update=_resum)
    factor: bpy.props.FloatProperty(name="Factor", description="Strength factor of this light in the total "
                                    "(negative subtracts it)", default=1.0, soft_min=0.0, soft_max=10.0,
                                    update=_resum)
    bands: bpy.props.IntProperty(name="Bands", default=0, min=0)
    coefficients: bpy.props.FloatVectorProperty(
        name="Coefficients", description="SH light coefficients (rows k = l(l+1)+m, RGB), Blender frame",
        size=(LIGHT_ROWS, 3), default=[(0.0, 0.0, 0.0)] * LIGHT_ROWS)
    centre: bpy.props.FloatVectorProperty(
        name="Centre", description="Where the light was projected from (the baked group's bounds centre)",
        size=3, default=(0.0, 0.0, 0.0))
    bounds_min: bpy.props.FloatVectorProperty(name="Group Bounds Min", size=3, default=(0.0, 0.0, 0.0))
    bounds_max: bpy.props.FloatVectorProperty(name="Group Bounds Max", size=3, default=(0.0, 0.0, 0.0))
    angle_from_distant: bpy.props.FloatProperty(
        name="Angle From Distant", description="Largest angle (degrees) between the light's direction seen "
        "from the group's centre and from a baked vertex", default=0.0)


classes = (SHPRT_PG_light_source,)
