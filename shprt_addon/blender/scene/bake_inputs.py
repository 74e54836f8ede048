"""Reading the objects of a bake, and its occluders, from the evaluated depsgraph into arrays."""

import numpy as np

from ...core.bake.trace_points import choose_sample_points

#: Object types whose evaluated geometry can cast shadows (curves, text, surfaces
#: and metaballs convert to meshes through the depsgraph).
GEOMETRY_TYPES = {'MESH', 'CURVE', 'FONT', 'SURFACE', 'META'}

#: A triangle whose area is below this fraction of the squared scene diagonal is
#: dropped from the occluders (it cannot block a ray) and counted.
ZERO_AREA_FRACTION = 1e-14

#: Coordinates at or beyond float32's range cannot be traced (the occluder scene is
#: float32). Blender itself stores an infinite coordinate set from Python as this
#: value, so it counts as infinite.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def _finite_coordinates(positions):
    return bool(np.all(np.isfinite(positions)) and np.all(np.abs(positions) < FLOAT32_MAX))


def triangle_areas(positions, triangles):
    """(t,) float64 areas of triangles (t, 3) of vertex indices into positions (v, 3)."""
    a, b, c = positions[triangles[:, 0]], positions[triangles[:, 1]], positions[triangles[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def drop_normals_of_zero_area_vertices(arrays):
    """Zero the corner normals of vertices that lie only on zero-area triangles.

    Blender gives a zero-area face the normal +Z, which would make such vertices
    trace as if they faced up; with a zero normal they get zero transfer and are
    counted as degenerate (core/bake/trace_points.py). The threshold is the object's own
    ZERO_AREA_FRACTION of its squared diagonal. Returns how many vertices.
    """
    if arrays.triangles.shape[0] == 0:
        return 0
    used = np.unique(arrays.triangles)
    span = arrays.positions[used].max(axis=0) - arrays.positions[used].min(axis=0)
    diagonal = float(np.linalg.norm(span))
    good = triangle_areas(arrays.positions, arrays.triangles) > ZERO_AREA_FRACTION * max(diagonal, 1e-300) ** 2
    on_good = np.zeros(arrays.positions.shape[0], dtype=bool)
    on_good[arrays.triangles[good].ravel()] = True
    only_degenerate = np.zeros(arrays.positions.shape[0], dtype=bool)
    only_degenerate[used] = ~on_good[used]
    if np.any(only_degenerate):
        arrays.corner_normals[only_degenerate[arrays.corner_vertices]] = 0.0
    return int(only_degenerate.sum())


class BakeInputError(ValueError):
    """The objects given to a bake cannot be baked as they are; the message says why and what to do."""


class MeshArrays:
    """World-space arrays of one evaluated mesh.

    positions (v, 3) float64; corner_vertices (c,) int64; corner_normals (c, 3)
    float64; triangles (t, 3) int64 vertex indices; triangle_corners (t, 3) int64.
    """

    def __init__(self, positions, corner_vertices, corner_normals, triangles, triangle_corners):
        self.positions, self.corner_vertices = positions, corner_vertices
        self.corner_normals, self.triangles = corner_normals, triangles
        self.triangle_corners = triangle_corners


def _foreach(collection, name, count, width, dtype):
    out = np.empty(count * width, dtype=dtype)
    if count:
        collection.foreach_get(name, out)
    return out.reshape(count, width) if width > 1 else out


def mesh_arrays(mesh, matrix_world):
    """MeshArrays of a mesh datablock placed by a 4x4 world matrix (normals by its inverse transpose)."""
    mesh.calc_loop_triangles()
    v = _foreach(mesh.vertices, "co", len(mesh.vertices), 3, np.float32).astype(np.float64)
    corners = _foreach(mesh.loops, "vertex_index", len(mesh.loops), 1, np.int32).astype(np.int64)
    normals = _foreach(mesh.corner_normals, "vector", len(mesh.corner_normals), 3, np.float32).astype(np.float64)
    tris = _foreach(mesh.loop_triangles, "vertices", len(mesh.loop_triangles), 3, np.int32).astype(np.int64)
    tri_corners = _foreach(mesh.loop_triangles, "loops", len(mesh.loop_triangles), 3, np.int32).astype(np.int64)
    m = np.array(matrix_world, dtype=np.float64)
    positions = v @ m[:3, :3].T + m[:3, 3]
    try:
        normal_matrix = np.linalg.inv(m[:3, :3]).T
    except np.linalg.LinAlgError:
        normal_matrix = np.zeros((3, 3))       # a zero scale: every normal degenerate
    return MeshArrays(positions, corners, normals @ normal_matrix.T, tris, tri_corners)


def _evaluated_arrays(obj, depsgraph):
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        return mesh_arrays(mesh, evaluated.matrix_world), len(mesh.vertices), len(mesh.loops)
    finally:
        evaluated.to_mesh_clear()


class BakeTarget:
    """One object to bake: the mesh datablock its results go into, world-space arrays, the points to trace.

    ``mesh`` is the object's own mesh, or, when the bake repairs the object
    (``--make-single-user``, ``--apply-modifiers``), a new mesh that is not yet the
    object's: :func:`commit_targets` gives it to the object once everything is
    written, and :func:`discard_targets` deletes it if the bake fails, so a failed or
    cancelled bake leaves objects and meshes as they were.
    """

    def __init__(self, obj, arrays, mesh=None, clears_modifiers=False):
        self.object = obj
        self.name = obj.name
        self.mesh = obj.data if mesh is None else mesh
        self.replaces_mesh = mesh is not None
        self.clears_modifiers = clears_modifiers
        self.arrays = arrays
        self.samples = choose_sample_points(arrays.positions, arrays.corner_vertices, arrays.corner_normals)


def check_linked_duplicates(objects, make_single_user):
    """Objects that share a mesh: one mesh cannot hold two objects' transfers.

    Refuses them (BakeInputError), or with ``make_single_user`` returns the names of
    the objects that will get their own copy of the mesh: every baked object sharing
    one, except the last user left. Nothing is changed here (gather_targets makes the
    copies, commit_targets assigns them).
    """
    import bpy
    baked = {obj.name for obj in objects}
    problems = []
    for obj in objects:
        sharing = [o for o in bpy.data.objects if o.data == obj.data and o.name != obj.name]
        if sharing:
            problems.append((obj, sharing))
    if not problems:
        return []
    if not make_single_user:
        obj, sharing = problems[0]
        others = ", ".join(f"'{o.name}'" for o in sharing[:3]) + (" ..." if len(sharing) > 3 else "")
        where = "also baked" if any(o.name in baked for o in sharing) else "not baked"
        raise BakeInputError(
            f"object '{obj.name}' shares mesh '{obj.data.name}' with {others} ({where}); one mesh "
            f"cannot hold two transfers: make them single-user (Object > Relation > Make Single User, "
            f"or --make-single-user)")
    users_left = {}
    repaired = []
    for obj, _ in problems:
        left = users_left.setdefault(obj.data.name, obj.data.users)
        if left > 1:
            users_left[obj.data.name] = left - 1
            repaired.append(obj.name)
    return repaired


def gather_targets(objects, depsgraph, apply_modifiers=False, single_user=()):
    """BakeTargets of mesh objects, read through the depsgraph; BakeInputError for what cannot be baked.

    single_user : names of objects that get their own copy of their mesh (check_linked_duplicates).
    The new meshes of repaired objects are made here but not assigned; on an error
    they are deleted again before it propagates.
    """
    if not objects:
        raise BakeInputError("no objects to bake: select mesh objects (or name them with --objects)")
    targets = []
    try:
        for obj in objects:
            targets.append(_gather_target(obj, depsgraph, apply_modifiers, obj.name in single_user))
    except BaseException:
        discard_targets(targets)
        raise
    return targets


def _gather_target(obj, depsgraph, apply_modifiers, single_user):
    if obj.type != 'MESH':
        raise BakeInputError(f"object '{obj.name}' is a {obj.type.lower()}, not a mesh, so it cannot hold "
                             f"baked attributes; convert it to a mesh, or add it to the occluders to cast shadows")
    arrays, eval_vertices, eval_corners = _evaluated_arrays(obj, depsgraph)
    applies = (eval_vertices, eval_corners) != (len(obj.data.vertices), len(obj.data.loops))
    if not applies:
        # Same counts can still hide a reordering modifier: the corners must name the same vertices.
        original = _foreach(obj.data.loops, "vertex_index", len(obj.data.loops), 1, np.int32)
        applies = not np.array_equal(original, arrays.corner_vertices)
    if applies and not apply_modifiers:
        names = ", ".join(m.name for m in obj.modifiers if m.show_viewport) or "?"
        raise BakeInputError(
            f"object '{obj.name}': its modifiers ({names}) change the mesh's topology ({len(obj.data.vertices)} -> "
            f"{eval_vertices} vertices), so per-vertex transfer cannot be stored on its mesh; apply the "
            f"modifiers first (or use --apply-modifiers)")
    if arrays.triangles.shape[0] == 0:
        raise BakeInputError(f"object '{obj.name}' has no faces to bake")
    if not _finite_coordinates(arrays.positions):
        raise BakeInputError(f"object '{obj.name}' has NaN or infinite vertex coordinates")
    drop_normals_of_zero_area_vertices(arrays)
    if applies:
        return BakeTarget(obj, arrays, _evaluated_mesh_copy(obj, depsgraph), clears_modifiers=True)
    if single_user:
        return BakeTarget(obj, arrays, obj.data.copy())
    return BakeTarget(obj, arrays)


def _evaluated_mesh_copy(obj, depsgraph):
    """A new mesh datablock holding the object's evaluated mesh (what --apply-modifiers makes its mesh)."""
    import bpy
    evaluated = obj.evaluated_get(depsgraph)
    return bpy.data.meshes.new_from_object(evaluated, preserve_all_data_layers=True, depsgraph=depsgraph)


def commit_targets(targets):
    """Give repaired objects their new meshes (dropping applied modifiers); call once everything is written."""
    import bpy
    for target in targets:
        if not target.replaces_mesh:
            continue
        obj, old = target.object, target.object.data
        if target.clears_modifiers:
            obj.modifiers.clear()
        obj.data = target.mesh
        if old.users == 0:               # an applied mesh nobody else uses: the new one takes its name
            name = old.name
            bpy.data.meshes.remove(old)
            target.mesh.name = name


def discard_targets(targets):
    """Delete the not-yet-assigned meshes of repaired objects (a bake that failed or was cancelled)."""
    import bpy
    for target in targets:
        if target.replaces_mesh and target.mesh is not None and target.mesh.users == 0:
            bpy.data.meshes.remove(target.mesh)
            target.mesh = None


def occluder_objects(collection):
    """Objects of a collection and its children that can cast shadows."""
    if collection is None:
        return []
    return [o for o in collection.all_objects if o.type in GEOMETRY_TYPES or o.instance_type != 'NONE']


def occluder_triangles(objects, depsgraph, cast=None):
    """World-space (vertices, triangles) of occluder objects and the instances they make.

    cast : optional set, filled with the names of the objects whose geometry went in
    (the occluders themselves and the objects they instance).
    """
    wanted = {o.original.name if hasattr(o, "original") else o.name for o in objects}
    parts = []
    for instance in depsgraph.object_instances:
        owner = instance.parent if instance.is_instance else instance.object
        if owner is None or owner.original.name not in wanted:
            continue
        obj = instance.object
        if obj.type not in GEOMETRY_TYPES:
            continue
        if cast is not None:
            cast.update((owner.original.name, obj.original.name))
        try:
            mesh = obj.to_mesh()
        except RuntimeError:
            continue
        try:
            if mesh is not None and len(mesh.polygons):
                arrays = mesh_arrays(mesh, instance.matrix_world)
                if not _finite_coordinates(arrays.positions):
                    raise BakeInputError(f"occluder object '{owner.original.name}' has NaN or infinite vertex "
                                         f"coordinates; fix it or take it out of the occluder collection")
                parts.append((arrays.positions, arrays.triangles))
        finally:
            obj.to_mesh_clear()
    return parts


def drop_zero_area(vertices, triangles, diagonal):
    """Triangles with area above ZERO_AREA_FRACTION * diagonal^2, and how many were dropped."""
    if triangles.shape[0] == 0:
        return triangles, 0
    keep = triangle_areas(vertices, triangles) > ZERO_AREA_FRACTION * max(diagonal, 1e-300) ** 2
    return triangles[keep], int(triangles.shape[0] - keep.sum())
