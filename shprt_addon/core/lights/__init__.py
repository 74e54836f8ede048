"""Blender's scene lights (sun, point, spot, area) as SH light, seen from a centre. No bpy use.

``cycles_units``: the radiance each light type has in Cycles (strength and units);
``caps``: uniform and weighted spherical caps (sun, point, spot);
``area_quadrature``: area lights over the solid angle they subtend;
``sources``: the light description and the one entry point, :func:`project_light_source`;
``radiance``: a light's radiance ray by ray, for pictures (project-env --preview).
"""
