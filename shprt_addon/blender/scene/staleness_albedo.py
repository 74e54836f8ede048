"""Whether the colours a bake's bounces read are still the scene's: the albedo fingerprint.

A bake with bounces (core/bake/bounces.py) reads every shadow caster's diffuse albedo
through materials.read_part_albedo. Its fingerprint here hashes what produces that
albedo rather than the albedo itself, the same way at the bake and at the check: for
every instance that casts shadows (the baked group and the occluders, the rule of
bake_inputs.casting_instances), each material slot's colour source
(materials.material_colour_source: a constant colour, an image with its file, colour
space and pixels, a colour attribute's name, or the fallback's reason) and what of its
mesh the source reads (the faces' material indices, the colour attribute's values, the
UV map under an image). Positions are not in it: geometry_hash and inputs_hash cover
them.

A bake without bounces reads no colour, and an ``--albedo`` override replaces every
material: neither stores this fingerprint, so no colour edit makes them stale.
"""

import hashlib

import numpy as np

from ...core.bake.staleness import DIGEST_DIGITS, array_digest, combined_digest
from .bake_inputs import casting_instances
from .materials import material_colour_source, own_materials, read_corner_colours, read_corner_uvs

#: The metadata key of the albedo fingerprint (absent: the bake read no material colour).
ALBEDO_HASH_KEY = "albedo_hash"


def _image_digest(image, cache):
    """Digest of an image as the gather reads it: its name, source, file, colour space, size and pixels."""
    if image.name not in cache:
        try:
            count = len(image.pixels)          # loads the file's pixels, as the gather's read does
        except (RuntimeError, ReferenceError):
            count = 0
        pixels = np.empty(count, dtype=np.float32)
        if count:
            image.pixels.foreach_get(pixels)
        header = "|".join([image.name, image.source, image.filepath, image.colorspace_settings.name,
                           f"{tuple(image.size)}"])
        cache[image.name] = array_digest(np.frombuffer(header.encode(), np.uint8), pixels)
    return cache[image.name]


def _source_digest(source, mesh, cache):
    """Digest of one material slot's colour source and what of ``mesh`` it reads."""
    kind = source[0]
    if kind == "constant":
        return array_digest(np.frombuffer(b"constant", np.uint8), np.asarray(source[1], dtype=np.float32))
    if kind == "attribute":
        colours = read_corner_colours(mesh, source[1])
        name = (source[1] or "(render colour)").encode()
        return array_digest(np.frombuffer(b"attribute" + name, np.uint8),
                            np.zeros(0, np.float32) if colours is None else colours.astype(np.float32))
    if kind == "image":
        image, uv_name = source[1], source[2]
        uvs = read_corner_uvs(mesh, uv_name)
        return array_digest(np.frombuffer(b"image" + (uv_name or "").encode(), np.uint8),
                            np.frombuffer(_image_digest(image, cache).encode(), np.uint8),
                            np.zeros(0, np.float32) if uvs is None else uvs.astype(np.float32))
    return array_digest(np.frombuffer(f"fallback{source[1]}".encode(), np.uint8))


def instance_albedo_digest(obj, cache):
    """Digest of what the gather reads of one evaluated object's colours: its slots' sources, in slot
    order, and its faces' material indices (obj.data, the evaluated mesh)."""
    mesh = obj.data
    materials = own_materials(obj) or [None]
    key = (mesh.as_pointer(), tuple(0 if m is None else m.as_pointer() for m in materials))
    if key not in cache:
        indices = np.zeros(len(mesh.polygons), dtype=np.int32)
        if len(indices):
            mesh.polygons.foreach_get("material_index", indices)
        digest = hashlib.sha1(array_digest(indices).encode())
        for material in materials:
            digest.update(_source_digest(material_colour_source(material), mesh, cache).encode())
        cache[key] = digest.hexdigest()[:DIGEST_DIGITS]
    return cache[key]


def albedo_inputs_hash(group, depsgraph, scope, collection, cache=None):
    """Digest of every shadow caster's albedo sources (the group's own objects and the occluders
    chosen by ``scope`` and ``collection``), whatever their order."""
    cache = {} if cache is None else cache
    digests = [f"b{instance_albedo_digest(obj.evaluated_get(depsgraph), cache)}" for obj in group]
    for _name, _kind, _is_instance, instance in casting_instances(depsgraph, {o.name for o in group}, scope,
                                                                  collection):
        digests.append(f"c{instance_albedo_digest(instance.object, cache)}")
    return combined_digest(digests)
