"""Whether a baked object still matches what its bake saw: itself, what shadowed it, its light,
and, for a bake with bounces, the colours of what it gathered from (staleness_albedo.py).

A bake stores (core/bake/staleness.py) a digest of its *inputs*: for every instance
that cast shadows (the baked group and the occluders, chosen by the same rule as the
bake: bake_inputs.casting_instances), its world matrix and its evaluated mesh's raw
arrays (vertex coordinates, corner vertices, face starts; for baked objects, whose
normals are traced, whatever of their normals does not follow from those). Those determine every triangle and sample point the
bake traced, so the check recomputes them instead: a few bulk reads per mesh, no
triangulation, no transform, no sample-point choice, and a mesh instanced many times is
read once. It runs after every edit (the panel), so this is what keeps it cheap.

A mismatch is reported as stale without recomputing the traced arrays themselves
(``group_hash``, kept for the record): it would cost as much as reading a bake, and
would clear only edits that cancel exactly.
"""

import numpy as np

from ...core.bake.staleness import array_digest, combined_digest, geometry_hash, light_hash
from .bake_inputs import GEOMETRY_TYPES, casting_instances, gather_targets, read_bulk as _read
from .light_store import stored_light
from .staleness_albedo import ALBEDO_HASH_KEY, albedo_inputs_hash


def _mesh_digest(mesh, with_normals):
    """Digest of a mesh's raw arrays: float32 coordinates, corner vertices, face starts (and its normals).

    Normals count only through what is not already a function of the rest: a mesh whose
    normals are all per vertex (smooth) or all per face (flat) computes them from its
    coordinates and faces, so only its normals domain is hashed; mixed, sharp-edged or
    custom normals (domain 'CORNER') are hashed as they are.
    """
    co = _read(mesh, "position", "vector", len(mesh.vertices), 3, np.float32,
               lambda out: mesh.vertices.foreach_get("co", out))
    corners = _read(mesh, ".corner_vert", "value", len(mesh.loops), 1, np.int32,
                    lambda out: mesh.loops.foreach_get("vertex_index", out))
    starts = np.empty(len(mesh.polygons), np.int32)
    if len(starts):
        mesh.polygons.foreach_get("loop_start", starts)
    arrays = [co, corners, starts]
    if with_normals:
        domain = mesh.normals_domain
        arrays.append(np.frombuffer(domain.encode(), np.uint8))
        if domain == 'CORNER':
            normals = np.empty(len(mesh.corner_normals) * 3, np.float32)
            if len(normals):
                mesh.corner_normals.foreach_get("vector", normals)
            arrays.append(normals)
    return array_digest(*arrays)


def _instance_digest(obj, matrix_world, with_normals, cache):
    """Digest of one shadow-casting instance: its world matrix and evaluated mesh (obj.data)."""
    key = (obj.data.as_pointer(), with_normals)              # many instances of one mesh: read once
    if key not in cache:
        cache[key] = _mesh_digest(obj.data, with_normals)
    return combined_digest([f"m{array_digest(np.array(matrix_world, dtype=np.float32))}", f"g{cache[key]}"])


def object_inputs_hash(obj, depsgraph, cache=None):
    """Digest of a baked object's own inputs (its evaluated mesh with normals, and where it is)."""
    evaluated = obj.evaluated_get(depsgraph)
    return _instance_digest(evaluated, evaluated.matrix_world, True, {} if cache is None else cache)


def group_inputs_hash(group, depsgraph, scope, collection, cache=None):
    """(inputs hash of the whole group and its occluders, {name: object_inputs_hash} of each group object).

    group : the baked objects; scope, collection : what cast shadows (bake_inputs.read_bake_inputs).
    cache : dict of mesh digests already read in this check.
    """
    cache = {} if cache is None else cache
    own = {obj.name: object_inputs_hash(obj, depsgraph, cache) for obj in group}
    digests = [f"b{d}" for d in own.values()]
    for _name, _kind, _is_instance, instance in casting_instances(depsgraph, set(own), scope, collection):
        digests.append(f"c{_instance_digest(instance.object, instance.matrix_world, False, cache)}")
    return combined_digest(digests), own


def scene_light(scene):
    """The light a bake in ``scene`` is designed for: its stored light, or None (none stored, or the
    add-on's settings not registered, as in a script that bakes through bake_objects only)."""
    return stored_light(scene) if hasattr(scene, "shprt") else None


def bake_fingerprints(group, depsgraph, scope, collection, albedo=False):
    """Metadata of a bake's group for each object: {name: {key: value}} (read by stale_reason).

    albedo : the bake read the materials' colours (bounces without an --albedo override):
    its fingerprint of them is kept too (staleness_albedo.py), so a colour edit makes it stale."""
    cache = {}
    inputs, own = group_inputs_hash(group, depsgraph, scope, collection, cache)
    light = scene_light(depsgraph.scene)
    shared = {"inputs_hash": inputs, "light_hash": light_hash(light),
              "occluders": {"scope": scope, "collection": collection.name if collection is not None else "",
                            "group": [obj.name for obj in group]}}
    if albedo:
        shared[ALBEDO_HASH_KEY] = albedo_inputs_hash(group, depsgraph, scope, collection)
    return {name: dict(shared, object_inputs_hash=digest) for name, digest in own.items()}


def stale_reason(obj, metadata, depsgraph):
    """Why the object's bake no longer matches the scene, or '' when it is up to date."""
    when = metadata.get("baked_at", "?")
    if "inputs_hash" not in metadata:
        return _own_geometry_reason(obj, metadata, depsgraph)       # a bake from before group hashes
    import bpy
    cache = {}
    if object_inputs_hash(obj, depsgraph, cache) != metadata.get("object_inputs_hash"):
        return f"it was edited or moved after the bake of {when}"
    if metadata.get("uv_hash"):                 # a texel bake: its maps are laid out by the UV map
        from .texel_inputs import uv_digest
        uv_name = metadata.get("uv_map", "")
        now = uv_digest(obj.evaluated_get(depsgraph).data, uv_name)
        if now is None:
            return f"its UV map '{uv_name}' was removed or renamed after the bake of {when}"
        if now != metadata["uv_hash"]:
            return f"its UV map '{uv_name}' was edited after the bake of {when}"
    recorded = metadata.get("light_hash", "")
    if recorded and light_hash(scene_light(depsgraph.scene)) != recorded:
        return f"the light changed after the bake of {when}"
    occluders = metadata.get("occluders", {})
    group = []
    for name in occluders.get("group", [obj.name]):
        member = bpy.data.objects.get(name)
        if member is None or member.type not in GEOMETRY_TYPES:
            return f"object '{name}', baked with it, was renamed or deleted after the bake of {when}"
        group.append(member)
    collection = None
    if occluders.get("collection"):
        collection = bpy.data.collections.get(occluders["collection"])
        if collection is None:
            return f"its occluder collection '{occluders['collection']}' is gone"
    inputs, _ = group_inputs_hash(group, depsgraph, occluders.get("scope", "scene"), collection, cache)
    if inputs != metadata["inputs_hash"]:
        return f"something that casts shadows on it changed, appeared or went away after the bake of {when}"
    recorded = metadata.get(ALBEDO_HASH_KEY)
    if recorded and albedo_inputs_hash(group, depsgraph, occluders.get("scope", "scene"), collection) != recorded:
        return f"a material colour its bounces read changed after the bake of {when}"
    return ""


def texel_stale_reason(obj, depsgraph):
    """Why the object's texel bake (its mesh's shprt_texels) no longer matches the scene, or ''.

    A texel bake records the vertex bake's fingerprints (bake_fingerprints), checked the same way. One
    from before it did (no inputs_hash) recorded nothing to check against: it counts as up to date, as
    it exported before (it has no geometry_hash either, which a vertex bake of that age is checked by)."""
    metadata = obj.data.get("shprt_texels")
    if metadata is None:
        return ""
    metadata = metadata.to_dict() if hasattr(metadata, "to_dict") else dict(metadata)
    if "inputs_hash" not in metadata:
        return ""
    return stale_reason(obj, metadata, depsgraph)


def _own_geometry_reason(obj, metadata, depsgraph):
    try:
        target = gather_targets([obj], depsgraph)[0]
    except ValueError as error:
        return str(error)
    if geometry_hash(target.samples.positions, target.samples.normals) != metadata.get("geometry_hash"):
        return f"it was edited or moved after the bake of {metadata.get('baked_at', '?')}"
    return ""
