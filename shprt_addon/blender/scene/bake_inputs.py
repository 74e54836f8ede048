"""Reading a bake from the scene into arrays: the objects baked, and everything that casts shadows on them.

The scene goes down once: :func:`read_bake_inputs` checks the objects to bake, reads
each one's evaluated mesh into world-space arrays and its sample points
(:class:`BakeTarget`), and reads every other shadow caster from one pass over the
evaluated depsgraph's instances (:func:`gather_occluders`).

What casts shadows (``occluders``, interface "Wave 2"):

- ``'scene'`` (the default): what Cycles renders. Every object instance of the evaluated
  (viewport) depsgraph whose geometry converts to triangles - meshes, geometry nodes,
  curves, text, surfaces, metaballs, and the instances collections, particles and
  geometry nodes make - that renders: the depsgraph already leaves out objects hidden in
  the viewport or the view layer and excluded collections; of the rest, an object casts
  shadows unless it is disabled in renders (its own ``hide_render``, or every collection
  path to it disabled in renders) or its Cycles ray visibility has Shadow off
  (``visible_shadow``, on the instancer and on the instanced object). Holdout and
  indirect-only objects are kept as shadow casters.
- ``'group'``: only the baked objects themselves shadow each other.
- An occluder collection adds its objects (and what they instance) in either case,
  whatever their render settings, as long as the depsgraph evaluates them.

Only what the viewport depsgraph evaluates can be read (Python cannot make a render
depsgraph), so modifiers and geometry nodes are taken with their viewport settings.
"""

import numpy as np

from ...core.bake.geometry import TriangleShapes, drop_degenerate, vertex_spacing, vertices_only_on_degenerate
from ...core.bake.trace_points import choose_sample_points

#: Object types whose evaluated geometry can cast shadows (curves, text, surfaces
#: and metaballs convert to meshes through the depsgraph).
GEOMETRY_TYPES = {'MESH', 'CURVE', 'FONT', 'SURFACE', 'META'}

#: Coordinates at or beyond float32's range cannot be traced (the occluder scene is
#: float32). Blender itself stores an infinite coordinate set from Python as this
#: value, so it counts as infinite.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def _finite_coordinates(positions):
    return bool(np.all(np.isfinite(positions)) and np.all(np.abs(positions) < FLOAT32_MAX))


def drop_normals_of_zero_area_vertices(arrays):
    """Zero the corner normals of vertices that lie only on zero-area triangles.

    Blender gives a zero-area face the normal +Z, which would make such vertices
    trace as if they faced up; with a zero normal they get zero transfer and are
    counted as degenerate (core/bake/trace_points.py). A triangle is degenerate by its
    own shape (core/bake/geometry.py: DEGENERATE_AREA_FRACTION of its longest edge
    squared), measured once in ``arrays.degenerate``. Returns how many vertices.
    """
    if arrays.triangles.shape[0] == 0:
        return 0
    only_degenerate = vertices_only_on_degenerate(arrays.triangles, arrays.degenerate,
                                                  arrays.positions.shape[0])
    if np.any(only_degenerate):
        arrays.corner_normals[only_degenerate[arrays.corner_vertices]] = 0.0
    return int(only_degenerate.sum())


class BakeInputError(ValueError):
    """The objects given to a bake cannot be baked as they are; the message says why and what to do."""


class MeshArrays:
    """World-space arrays of one evaluated mesh.

    positions (v, 3) float64; corner_vertices (c,) int64; corner_normals (c, 3)
    float64; triangles (t, 3) int64 vertex indices; triangle_corners (t, 3) int64.
    degenerate (t,) bool, the zero-area triangles (core/bake/geometry.py:
    DEGENERATE_AREA_FRACTION), and spacing (v,) float64, each vertex's one-ring scale (the
    ray lift's local scale): measured together, once, when first asked for; winding 1.0,
    or -1.0 where the world matrix mirrors (the triangles' right-hand normals then point
    inwards).
    """

    def __init__(self, positions, corner_vertices, corner_normals, triangles, triangle_corners):
        self.positions, self.corner_vertices = positions, corner_vertices
        self.corner_normals, self.triangles = corner_normals, triangles
        self.triangle_corners = triangle_corners
        self._degenerate = self._spacing = self._shapes = None
        self.winding = 1.0          # -1 where the world matrix mirrors (mesh_arrays)

    def _measure(self):
        # One TriangleShapes (areas, edge lengths, winding normals, centroids) for both; the
        # results are kept, the shapes only until the sample points take them (take_shapes).
        shapes = TriangleShapes(self.positions, self.triangles, centroids=True)
        self._degenerate = shapes.degenerate
        self._spacing = vertex_spacing(self.triangles, shapes, self.positions.shape[0])
        self._shapes = shapes

    def take_shapes(self):
        """The TriangleShapes measured with ``degenerate`` and ``spacing`` (measured now if not yet),
        handed over once: the arrays keep no reference (on a million triangles they are 100 MB)."""
        if self._shapes is None:
            self._measure()
        shapes, self._shapes = self._shapes, None
        return shapes

    @property
    def degenerate(self):
        if self._degenerate is None:
            self._measure()
        return self._degenerate

    @property
    def spacing(self):
        if self._spacing is None:
            self._measure()
        return self._spacing


def _foreach(collection, name, count, width, dtype):
    out = np.empty(count * width, dtype=dtype)
    if count:
        collection.foreach_get(name, out)
    return out.reshape(count, width) if width > 1 else out


def read_bulk(mesh, attribute, field, count, width, dtype, fallback):
    """(count * width,) array of a mesh's data, through its generic attribute where there is one.

    An attribute's data is one contiguous array of the asked type, which foreach_get
    copies whole (126k corners: 0.01 ms); ``mesh.loops`` and ``mesh.vertices`` go
    element by element through RNA (7 ms and 0.7 ms). fallback(out) fills ``out`` the
    old way, for a mesh without the attribute.
    """
    out = np.empty(count * width, dtype)
    if count:
        layer = mesh.attributes.get(attribute)
        if layer is not None:
            layer.data.foreach_get(field, out)
        else:
            fallback(out)
    return out


def mesh_arrays(mesh, matrix_world):
    """MeshArrays of a mesh datablock placed by a 4x4 world matrix (normals by its inverse transpose)."""
    mesh.calc_loop_triangles()
    v = read_bulk(mesh, "position", "vector", len(mesh.vertices), 3, np.float32,
                  lambda out: mesh.vertices.foreach_get("co", out)).reshape(-1, 3).astype(np.float64)
    corners = read_bulk(mesh, ".corner_vert", "value", len(mesh.loops), 1, np.int32,
                        lambda out: mesh.loops.foreach_get("vertex_index", out)).astype(np.int64)
    normals = _foreach(mesh.corner_normals, "vector", len(mesh.corner_normals), 3, np.float32).astype(np.float64)
    tri_corners = _foreach(mesh.loop_triangles, "loops", len(mesh.loop_triangles), 3, np.int32).astype(np.int64)
    tris = corners[tri_corners]      # a triangle's vertices are its corners' (loop_triangles' "vertices")
    m = np.array(matrix_world, dtype=np.float64)
    positions = v @ m[:3, :3].T + m[:3, 3]
    try:
        normal_matrix = np.linalg.inv(m[:3, :3]).T
    except np.linalg.LinAlgError:
        normal_matrix = np.zeros((3, 3))       # a zero scale: every normal degenerate
    arrays = MeshArrays(positions, corners, normals @ normal_matrix.T, tris, tri_corners)
    # A mirroring matrix reverses the triangles' winding in world space (Blender's normals
    # stay outward, through the inverse transpose): the geometric normals must follow suit.
    arrays.winding = -1.0 if np.linalg.det(m[:3, :3]) < 0 else 1.0
    return arrays


def _evaluated_arrays(obj, depsgraph):
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        return mesh_arrays(mesh, evaluated.matrix_world), len(mesh.vertices), len(mesh.loops)
    finally:
        evaluated.to_mesh_clear()


#: What casts shadows on a bake: (name, label, description), defined once for the panel,
#: the command line and the docs.
OCCLUDER_SCOPES = (
    ("scene", "Scene", "Every visible object that renders casts shadows, as in Cycles; the selection "
                       "chooses only what is baked"),
    ("group", "Group Only", "Only the baked objects shadow each other"),
)
OCCLUDER_SCOPE_NAMES = tuple(name for name, _, _ in OCCLUDER_SCOPES)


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
        self.samples = sample_points_of(arrays)


def sample_points_of(arrays):
    """The points a bake traces for one MeshArrays (core/bake/trace_points.py); the bounce
    gather traces an occluder's points the same way."""
    shapes = arrays.take_shapes()
    return choose_sample_points(arrays.positions, arrays.corner_vertices, arrays.corner_normals,
                                arrays.spacing, arrays.triangles, arrays.triangle_corners,
                                ~arrays.degenerate, arrays.winding, shapes)


class OccluderCensus:
    """What cast shadows in one bake, for the report's ``occluders`` entry.

    objects : distinct objects whose own geometry went in (the baked ones included);
    instances : instances (of collections, particles, geometry nodes) that went in;
    by_type : both counted by the type of the object whose geometry it is;
    triangles : triangles put into the occluder scene.
    """

    def __init__(self, scope, collection):
        self.scope, self.collection = scope, collection
        self.objects, self.instances, self.triangles = set(), 0, 0
        self.by_type = {}

    def add(self, name, kind, is_instance, triangles):
        if is_instance:
            self.instances += 1
        else:
            self.objects.add(name)
        self.by_type[kind] = self.by_type.get(kind, 0) + 1
        self.triangles += triangles

    def as_report(self):
        return {"scope": self.scope, "collection": self.collection, "objects": len(self.objects),
                "instances": self.instances, "by_type": dict(sorted(self.by_type.items())),
                "triangles": self.triangles}


class BakeInputs:
    """Everything a bake reads from the scene, as arrays.

    targets : list of BakeTarget, in the order given (each object once).
    occluder_parts : list of (positions (v, 3) float64, triangles (t, 3) int64) in world
        space: the targets' own meshes first, then every other shadow caster.
    census : OccluderCensus. notes : list of str for the report. repaired : names made single-user.
    """

    def __init__(self, targets, occluder_parts, census, notes, repaired):
        self.targets, self.occluder_parts, self.census = targets, occluder_parts, census
        self.notes, self.repaired = notes, repaired


def read_bake_inputs(objects, depsgraph, scope="scene", collection=None, make_single_user=False,
                     apply_modifiers=False, on_part=None):
    """Check the objects to bake and read them and their occluders into arrays (BakeInputs).

    scope : one of OCCLUDER_SCOPE_NAMES; collection : an occluder collection or None.
    on_part : optional callable(owner name, evaluated object, mesh, MeshArrays, samples=None)
        called for every part of ``occluder_parts``, in order, while its mesh exists (a
        baked object's with its SamplePoints); what it returns
        is kept in ``BakeInputs.part_extras`` (the bounce gather reads materials this way).
    Raises BakeInputError, having deleted any mesh it made, for what cannot be baked.
    """
    if scope not in OCCLUDER_SCOPE_NAMES:
        raise BakeInputError(f"occluders must be one of {', '.join(OCCLUDER_SCOPE_NAMES)}, got {scope!r}")
    # An object given twice (a script's list; the command line refuses --objects A,A) is baked
    # once: twice would stage two sets of attributes on one mesh and leave them named SHPRT_T0.001 ...
    unique = {}
    for obj in objects:
        unique.setdefault(obj.name, obj)
    objects = list(unique.values())
    repaired = check_linked_duplicates(objects, make_single_user)
    notes = [f"made single-user: {', '.join(repaired)}"] if repaired else []
    targets = gather_targets(objects, depsgraph, apply_modifiers, repaired)
    try:
        parts, census, hidden = gather_occluders(depsgraph, targets, scope, collection, on_part)
    except BaseException:
        discard_targets(targets)
        raise
    if hidden:
        # The depsgraph does not evaluate hidden objects, so they cannot cast shadows:
        # say so rather than bake a silently unshadowed result.
        shown = ", ".join(f"'{n}'" for n in hidden[:5]) + (" ..." if len(hidden) > 5 else "")
        notes.append(f"{len(hidden)} occluder object(s) hidden in the view layer cast no shadow: {shown}")
    inputs = BakeInputs(targets, parts, census, notes, repaired)
    inputs.part_extras = getattr(parts, "extras", None)
    return inputs


def check_linked_duplicates(objects, make_single_user):
    """Objects that share a mesh: one mesh cannot hold two objects' transfers.

    Refuses them (BakeInputError), or with ``make_single_user`` returns the names of
    the objects that will get their own copy of the mesh: every baked object sharing
    one, except the last user left. Nothing is changed here (gather_targets makes the
    copies, commit_targets assigns them).
    """
    import bpy
    baked = {obj.name for obj in objects}
    meshes = {obj.data.name_full for obj in objects if obj.type == 'MESH'}
    users = {}                                  # mesh -> every object using it, in one pass
    for other in bpy.data.objects:
        if other.type == 'MESH' and other.data is not None and other.data.name_full in meshes:
            users.setdefault(other.data.name_full, []).append(other)
    problems = []
    for obj in objects:
        sharing = [o for o in users.get(obj.data.name_full, []) if o.name != obj.name] if obj.type == 'MESH' else []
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


def default_bake_objects(scene, depsgraph):
    """(objects, notes): what a bake takes when it is given no objects: the scene's visible mesh
    objects, in the scene's order, except those that cannot hold a bake, which a note names: linked
    from a library (its attributes would vanish on save: check_bakeable; it still casts shadows) and
    meshes with no face once evaluated (a helper edge or point mesh). Named explicitly they are
    refused as before."""
    objects, linked, faceless = [], [], []
    for obj in scene.objects:
        if obj.type != 'MESH' or not obj.visible_get():
            continue
        if obj.library is not None or obj.data.library is not None:
            linked.append(obj.name)
        elif len(obj.evaluated_get(depsgraph).data.polygons) == 0:
            faceless.append(obj.name)
        else:
            objects.append(obj)
    notes = []
    for names, why in ((linked, "linked from a library (make them local to bake them; they still cast shadows)"),
                       (faceless, "with no faces to hold a bake")):
        if names:
            shown = ", ".join(f"'{n}'" for n in names[:5]) + (" ..." if len(names) > 5 else "")
            notes.append(f"not baked, {len(names)} object(s) {why}: {shown}")
    return objects, notes


def check_bakeable(obj, apply_modifiers=False, applies=False):
    """BakeInputError when an object's mesh cannot keep what a bake writes into it.

    applies : whether the bake would replace its mesh by the evaluated one (--apply-modifiers).
    """
    if obj.type != 'MESH':
        raise BakeInputError(f"object '{obj.name}' is a {obj.type.lower()}, not a mesh, so it cannot hold "
                             f"baked attributes; convert it to a mesh, or add it to the occluders to cast shadows")
    if obj.data.is_editmode:
        # Edit Mode keeps the mesh in an edit copy: attributes are written into the copy
        # (with no corners yet to hold them), and leaving Edit Mode overwrites the mesh.
        raise BakeInputError(f"object '{obj.name}' is in Edit Mode: leave it (Tab) before baking")
    for what, block in ((f"object '{obj.name}'", obj), (f"object '{obj.name}': its mesh '{obj.data.name}'", obj.data)):
        if block.library is not None:
            # A linked datablock is read from its library on every load: attributes
            # written here would be gone after saving and reopening.
            raise BakeInputError(f"{what} is linked from library '{block.library.name}' "
                                 f"({block.library.filepath}), so baked attributes would vanish on save; make it "
                                 f"local (Object > Relation > Make Local > Selected Objects and Data) and bake again")
    keys = obj.data.shape_keys
    if applies and apply_modifiers and keys is not None and len(keys.key_blocks):
        raise BakeInputError(f"object '{obj.name}': Modifier cannot be applied to a mesh with shape keys "
                             f"(mesh '{obj.data.name}' has {len(keys.key_blocks)}); apply or remove its shape keys "
                             f"first, or bake it without applying its modifiers")


def _gather_target(obj, depsgraph, apply_modifiers, single_user):
    check_bakeable(obj)
    arrays, eval_vertices, eval_corners = _evaluated_arrays(obj, depsgraph)
    applies = (eval_vertices, eval_corners) != (len(obj.data.vertices), len(obj.data.loops))
    if not applies:
        # Same counts can still hide a reordering modifier: the corners must name the same vertices.
        original = read_bulk(obj.data, ".corner_vert", "value", len(obj.data.loops), 1, np.int32,
                             lambda out: obj.data.loops.foreach_get("vertex_index", out))
        applies = not np.array_equal(original, arrays.corner_vertices)
    if applies and not apply_modifiers:
        names = ", ".join(m.name for m in obj.modifiers if m.show_viewport) or "?"
        raise BakeInputError(
            f"object '{obj.name}': its modifiers ({names}) change the mesh's topology ({len(obj.data.vertices)} -> "
            f"{eval_vertices} vertices), so per-vertex transfer cannot be stored on its mesh; apply the "
            f"modifiers first (or use --apply-modifiers)")
    check_bakeable(obj, apply_modifiers, applies)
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


def render_reachable_objects(scene):
    """Names of the scene's objects reached through collections that are not disabled in renders."""
    reachable, seen = set(), set()
    stack = [scene.collection]
    while stack:
        collection = stack.pop()
        if collection.name_full in seen:
            continue
        seen.add(collection.name_full)
        reachable.update(o.name for o in collection.objects)
        stack.extend(c for c in collection.children if not c.hide_render)
    return reachable


def _renders(owner, obj, reachable):
    """Whether an instance casts shadows in Cycles (the rule in this module's docstring)."""
    original = owner.original
    return (original.name in reachable and not original.hide_render and original.visible_shadow
            and obj.original.visible_shadow)


def casting_instances(depsgraph, group_names, scope="scene", collection=None):
    """The depsgraph's instances that cast shadows besides the group's own meshes.

    Yields (owner name, kind, is_instance, instance). The owner is the object itself, or
    for an instance the object that makes it; ``kind`` is the type of the object the
    geometry belongs to (a curve's evaluated mesh counts as 'CURVE'); ``is_instance``
    is False for an object's own geometry. As Cycles does, only entries whose evaluated
    data is a mesh carry geometry: a curve, text or surface object comes once as itself
    (curve data, skipped) and once as its evaluated mesh (an instance it makes of its
    own geometry). Each instance is valid only until the next one is asked for (the
    depsgraph's iterator), so read it at once.
    group_names : names of the baked objects (their own meshes come from their targets).
    """
    import bpy
    extra = {o.name for o in collection.all_objects} if collection is not None else set()
    reachable = render_reachable_objects(depsgraph.scene) if scope == "scene" else set()
    for instance in depsgraph.object_instances:
        obj = instance.object
        if obj is None or not isinstance(obj.data, bpy.types.Mesh):
            continue
        owner = instance.parent if instance.is_instance else obj
        if owner is None:
            continue
        name = owner.original.name
        own = not instance.is_instance or obj.original == owner.original
        if own and name in group_names:
            continue
        if name in extra or (scope == "scene" and _renders(owner, obj, reachable)):
            kind = owner.original.type if own else obj.original.type
            yield name, kind, not own, instance


class _Parts(list):
    """A list of parts with ``extras``: what on_part said of each (read_bake_inputs)."""

    extras = None


def gather_occluders(depsgraph, targets, scope="scene", collection=None, on_part=None):
    """World-space triangles of everything that casts shadows on ``targets``, read in one depsgraph pass.

    Returns (parts, census, hidden): parts a list of (positions (v, 3), triangles (t, 3))
    with the targets' own meshes first; census an OccluderCensus; hidden the sorted names
    of occluder-collection objects that cast nothing because they are hidden.
    """
    census = OccluderCensus(scope, collection.name if collection is not None else None)
    parts = _Parts()
    if on_part is not None:
        parts.extras = []
    for target in targets:
        parts.append((target.arrays.positions, target.arrays.triangles))
        if on_part is not None:
            evaluated = target.object.evaluated_get(depsgraph)
            mesh = evaluated.to_mesh()
            try:
                parts.extras.append(on_part(target.name, evaluated, mesh, target.arrays, target.samples))
            finally:
                evaluated.to_mesh_clear()
        census.add(target.name, 'MESH', False, target.arrays.triangles.shape[0])
    cast = set()
    for name, kind, is_instance, instance in casting_instances(depsgraph, {t.name for t in targets}, scope,
                                                                collection):
        obj = instance.object
        cast.update((name, obj.original.name))
        try:
            mesh = obj.to_mesh()
        except RuntimeError:
            continue
        try:
            if mesh is not None and len(mesh.polygons):
                arrays = mesh_arrays(mesh, instance.matrix_world)
                if not _finite_coordinates(arrays.positions):
                    raise BakeInputError(f"occluder object '{name}' has NaN or infinite vertex coordinates; "
                                         f"fix it, hide it from renders, or bake with the occluders of the group only")
                parts.append((arrays.positions, arrays.triangles))
                if on_part is not None:
                    parts.extras.append(on_part(name, obj, mesh, arrays))
                census.add(name, kind, is_instance, arrays.triangles.shape[0])
        finally:
            obj.to_mesh_clear()
    hidden = []
    if collection is not None:
        baked = {t.name for t in targets}
        hidden = sorted(o.name for o in collection.all_objects
                        if o.name not in cast and o.name not in baked and o.type in GEOMETRY_TYPES
                        and not o.visible_get())
    return parts, census, hidden


def drop_zero_area(vertices, triangles, known=()):
    """The non-degenerate triangles of the merged occluder set, and how many were dropped.

    known : the degenerate masks of its first parts (the baked meshes', ``arrays.degenerate``),
    so their areas are not measured twice (core/bake/geometry.py: drop_degenerate).
    """
    return drop_degenerate(vertices, triangles, known)
