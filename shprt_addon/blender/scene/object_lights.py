"""Scene lights projected from each baked object's own centre (``--light-centre object``).

By default every point, spot and area light is projected once, from the centre of the baked
group's bounds (light_sources.py). With the per-object centre each baked object gets its own
projection of each light, from the centre of its own bounds, stored on its mesh beside the
bake's metadata:

- ``mesh["shprt_light"]`` (OBJECT_LIGHT_KEY): ``{"centre": [x, y, z], "bounds": [min, max],
  "sources": {name: {"type", "bands", "coefficients" (bands**2 x 3, flattened row by row),
  "angle_from_distant"}}}``, Blender's frame, the same convention as ``scene.shprt.light_sources``.
- ``mesh["shprt_light_offset_L0"]`` .. ``L24`` (OFFSET_PREFIX): three floats each, the object's
  light minus the scene's stored light (the group's), for the preview: the SHPRT Preview group
  reads them with Object Attribute nodes (looked up on the object, then its mesh; 0 when
  missing, so an object without its own light shows the scene's), and adds them to the
  scene's light. Kept as a difference so that a world that changes live (the scene's total)
  needs no per-object update.

The object's light is the scene's stored total with each stored source that the object has
its own projection of replaced by that projection: world + sum over enabled sources of
factor x (own projection, else the group's). Toggles and factors stay the scene's
(:func:`rewrite_offsets` re-sums, as light_store.resum_light does for the scene).
"""

import numpy as np

from ...core.bands import MAX_BANDS, bands_from_n_coeffs

OBJECT_LIGHT_KEY = "shprt_light"
OFFSET_PREFIX = "shprt_light_offset_L"
#: Offsets for every coefficient the preview sums (core/bands.py's largest band count).
OFFSET_ROWS = MAX_BANDS * MAX_BANDS


def offset_name(k):
    return f"{OFFSET_PREFIX}{k}"


def own_centre(obj):
    """(3,) float64 centre of ``obj``'s world bounds: where its own lights are projected from."""
    from .light_sources import group_bounds_centre
    return group_bounds_centre([obj])


def project_object_lights(lights, objects, bands):
    """{object name: light_sources.project_lights' list} with each object seen from its own centre.

    Objects that share a mesh are refused (a ValueError naming them): the light is stored on
    the mesh, and each object has its own centre."""
    from .light_sources import group_points, project_lights
    users = {}
    for obj in objects:
        users.setdefault(obj.data.name, []).append(obj.name)
    for mesh, names in users.items():
        if len(names) > 1:
            raise ValueError(f"objects {', '.join(repr(n) for n in names)} share mesh '{mesh}': a light per object "
                             f"is stored on its mesh, so each needs its own (Make Single User), or use the group's "
                             f"centre")
    return {obj.name: project_lights(lights, own_centre(obj), bands, group_points([obj]), "the object's")
            for obj in objects}


def store_object_light(scene, obj, projected):
    """Write ``projected`` (project_lights' list for this object) on ``obj``'s mesh and its preview offsets."""
    sources = {}
    for p in projected:
        c = np.asarray(p["coefficients"], dtype=np.float64)
        if not np.all(np.isfinite(c)):
            raise ValueError(f"object '{obj.name}': refusing to store non-finite light '{p['name']}'")
        sources[p["name"]] = {"type": p["type"], "bands": bands_from_n_coeffs(c.shape[0]),
                              "coefficients": [float(v) for v in c.reshape(-1)],
                              "angle_from_distant": float(p["angle_from_distant"])}
    centre = projected[0]["centre"] if projected else own_centre(obj)
    bounds = projected[0]["bounds"] if projected else (centre, centre)
    obj.data[OBJECT_LIGHT_KEY] = {"centre": [float(v) for v in centre],
                                  "bounds": [[float(v) for v in b] for b in bounds], "sources": sources}
    write_offsets(scene, obj.data)


def clear_object_light(mesh):
    """Remove a mesh's own light and its preview offsets (it then shows the scene's light)."""
    for key in [OBJECT_LIGHT_KEY] + [offset_name(k) for k in range(OFFSET_ROWS)]:
        if key in mesh:
            del mesh[key]


def has_object_light(mesh):
    """Whether a mesh carries its own light record (a glTF file's extras imported as a custom
    property of the same name is a list, not a record, and does not count)."""
    if mesh is None or OBJECT_LIGHT_KEY not in mesh:
        return False
    record = mesh[OBJECT_LIGHT_KEY]
    return hasattr(record, "to_dict") and "sources" in record


def object_light_sources(mesh):
    """[{name, type, coefficients (bands**2, 3) float64, angle_from_distant}] of a mesh's own light."""
    if not has_object_light(mesh):
        return []
    record = mesh[OBJECT_LIGHT_KEY].to_dict()
    return [{"name": name, "type": s["type"], "angle_from_distant": float(s["angle_from_distant"]),
             "coefficients": np.array(s["coefficients"], dtype=np.float64).reshape(-1, 3)}
            for name, s in sorted(record["sources"].items())]


def object_light_centre(mesh):
    """((3,) centre, ((3,) min, (3,) max) bounds) the mesh's own light was projected from."""
    record = mesh[OBJECT_LIGHT_KEY].to_dict()
    return np.array(record["centre"], dtype=np.float64), tuple(np.array(b, dtype=np.float64)
                                                               for b in record["bounds"])


def _offset(scene, mesh):
    """(OFFSET_ROWS, 3) float64: the mesh's light minus the scene's stored total."""
    from .light_store import light_rows, stored_light_sources
    stored = {s["name"]: s for s in stored_light_sources(scene)}
    offset = np.zeros((OFFSET_ROWS, 3))
    for own in object_light_sources(mesh):
        group = stored.get(own["name"])
        if group is None or not group["enabled"]:
            continue                 # the scene does not add this light: neither does the object
        difference = light_rows(own["coefficients"], OFFSET_ROWS) - light_rows(group["coefficients"], OFFSET_ROWS)
        offset += group["factor"] * difference
    return offset


def write_offsets(scene, mesh):
    """The mesh's preview offsets (its light minus the scene's), from its record and the scene's toggles."""
    offset = _offset(scene, mesh)
    for k in range(OFFSET_ROWS):
        mesh[offset_name(k)] = [float(v) for v in offset[k]]
    # A custom property written from Python tags nothing: the viewport reads Object attributes
    # again when the objects that show the mesh are tagged.
    for obj in scene.objects:
        if obj.type == 'MESH' and obj.data == mesh:
            obj.update_tag(refresh={'OBJECT'})


def object_light(scene, mesh):
    """(bands**2, 3) float64 light of a mesh with its own light (the scene's total + its offset), or None."""
    from .light_store import stored_light
    total = stored_light(scene)
    if total is None or not has_object_light(mesh):
        return total
    bands = max([bands_from_n_coeffs(total.shape[0])] +
                [bands_from_n_coeffs(s["coefficients"].shape[0]) for s in object_light_sources(mesh)])
    from .light_store import light_rows
    return light_rows(total, bands * bands) + _offset(scene, mesh)[:bands * bands]


def meshes_with_own_light(scene):
    """The meshes of ``scene``'s objects that carry their own light (each once)."""
    seen, out = set(), []
    for obj in scene.objects:
        if obj.type == 'MESH' and has_object_light(obj.data) and obj.data.name not in seen:
            seen.add(obj.data.name)
            out.append(obj.data)
    return out


def rewrite_offsets(scene):
    """Every own-light mesh's offsets again (after the scene's sources or toggles changed)."""
    for mesh in meshes_with_own_light(scene):
        write_offsets(scene, mesh)


def replace_object_source(scene, mesh, name, coefficients, angle_from_distant):
    """A mesh's own projection of light ``name`` replaced (the light moved), offsets re-written."""
    record = mesh[OBJECT_LIGHT_KEY].to_dict()
    if name not in record["sources"]:
        return
    c = np.asarray(coefficients, dtype=np.float64)
    record["sources"][name].update(bands=bands_from_n_coeffs(c.shape[0]),
                                   coefficients=[float(v) for v in c.reshape(-1)],
                                   angle_from_distant=float(angle_from_distant))
    mesh[OBJECT_LIGHT_KEY] = record
    write_offsets(scene, mesh)


def windowed_object_lights(scene, window):
    """Apply ``window`` (a function of (bands**2, 3) coefficients) to every own-light mesh's sources."""
    for mesh in meshes_with_own_light(scene):
        record = mesh[OBJECT_LIGHT_KEY].to_dict()
        for s in record["sources"].values():
            c = window(np.array(s["coefficients"], dtype=np.float64).reshape(-1, 3))
            s["coefficients"] = [float(v) for v in c.reshape(-1)]
        mesh[OBJECT_LIGHT_KEY] = record
        write_offsets(scene, mesh)
