"""A bake job as one .npz file: what the tracing needs and nothing of Blender. No bpy use.

``bake FILE.blend ... --export-job JOB.npz`` writes one; ``trace JOB.npz --range
A:B`` (on any machine with numpy and embreex) traces a range of its sample points;
``apply-job`` writes the traced parts back into the .blend (docs/DISTRIBUTED.md).

The file is a plain ``np.savez`` archive read with ``allow_pickle=False``: every
field is a numeric array, and the settings, objects and light source are one JSON
string (a numpy unicode array), so loading a job can never run code. Its content
hash is sha256 over the arrays and the settings in a fixed order (:func:`content_hash`),
so a worker's part can say which job it belongs to, and a job changed after it was
written (or read back wrong) is refused.
"""

import hashlib
import json
import os
import zipfile
from dataclasses import dataclass, field

import numpy as np

#: Bumped whenever a field is added, removed or changes meaning; readers refuse others.
JOB_FORMAT = 1

#: The arrays of a job, in the order the content hash reads them, with their dtypes.
#: occluder_vertices (v, 3) and occluder_triangles (t, 3): every triangle that casts
#: shadows, merged, in world space (the worker builds its ray scene from exactly these).
#: points (n, 3), normals (n, 3): the sample points of every baked object, object after
#: object, so a point's row is its global index (the bake's first_index).
#: A job with bounces (settings["bounces"]) has after them the occluders' gather points
#: (core/bake/bounces.py's G), whose direct pass the workers trace too.
#: element_to_point (sum of elements,): each object's element -> its own point index, or -1.
#: light (bands**2, 3), or (0, 3) when the bake has none.
ARRAY_FIELDS = (
    ("occluder_vertices", np.float64, 2),
    ("occluder_triangles", np.int32, 2),
    ("points", np.float64, 2),
    ("normals", np.float64, 2),
    ("element_to_point", np.int64, 1),
    ("light", np.float64, 2),
)

#: Per-point arrays beyond positions and normals that bake_transfer takes as keyword
#: arguments are stored as ``point_<name>`` and listed in settings["point_arrays"].
POINT_ARRAY_PREFIX = "point_"


class JobFileError(ValueError):
    """A job or part file that cannot be used; the message is one line naming the file."""


@dataclass
class BakeJobData:
    """A bake job in memory.

    Attributes
    ----------
    occluder_vertices : (v, 3) float64, world space.
    occluder_triangles : (t, 3) int32 indices into occluder_vertices.
    points : (n, 3) float64 and normals : (n, 3) float64 (unit), the sample points.
    element_to_point : (e_total,) int64, per object (in ``objects`` order) its
        ``elements`` entries: the object's own point index of each element, or -1.
    light : (bands**2, 3) float64, or (0, 3) for none.
    settings : dict, JSON-able: ``transfer`` (TransferSettings fields), ``compression``,
        ``bake`` (repairs), ``objects`` (list of {name, domain, vertices, elements,
        points, degenerate}), ``light_source``, ``point_arrays`` (names), ``notes``.
    point_arrays : {name: (n, ...) array}, extra per-point keyword arguments of bake_transfer.
    """

    occluder_vertices: np.ndarray
    occluder_triangles: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    element_to_point: np.ndarray
    light: np.ndarray
    settings: dict
    point_arrays: dict = field(default_factory=dict)

    def __post_init__(self):
        for name, dtype, ndim in ARRAY_FIELDS:
            value = np.ascontiguousarray(getattr(self, name), dtype=dtype)
            if value.ndim != ndim:
                raise ValueError(f"job field {name} must have {ndim} dimensions, got shape {value.shape}")
            setattr(self, name, value)
        self.point_arrays = {k: np.ascontiguousarray(v) for k, v in sorted(self.point_arrays.items())}
        self.settings = dict(self.settings, point_arrays=sorted(self.point_arrays))
        n = self.points.shape[0]
        if self.points.shape != (n, 3) or self.normals.shape != (n, 3):
            raise ValueError(f"points and normals must both be (n, 3), got {self.points.shape}, {self.normals.shape}")
        for k, v in self.point_arrays.items():
            if v.shape[:1] != (n,):
                raise ValueError(f"per-point array {k} has {v.shape[0] if v.ndim else 0} rows for {n} points")
        # A job with bounces holds the whole gather point set: the objects' points, then the occluders'.
        counted = sum(o["points"] for o in self.objects) + self.occluder_points
        if counted != n:
            raise ValueError(f"the objects list {counted} sample points, the job holds {n}")
        if sum(o["elements"] for o in self.objects) != self.element_to_point.shape[0]:
            raise ValueError("the objects' element counts do not match element_to_point")

    @property
    def objects(self):
        return self.settings["objects"]

    @property
    def bounces(self):
        """The job's ``settings["bounces"]`` ({bounces, tolerance, albedo, occluder_points}), or None:
        a job with bounces carries the gather's first pass over every point of the ray scene."""
        return self.settings.get("bounces")

    @property
    def occluder_points(self):
        return int(self.bounces["occluder_points"]) if self.bounces else 0

    @property
    def point_count(self):
        return self.points.shape[0]

    def object_ranges(self):
        """[(object entry, first point, stop point, its element_to_point (e,))] in order."""
        out, first, elements = [], 0, 0
        for entry in self.objects:
            out.append((entry, first, first + entry["points"],
                        self.element_to_point[elements:elements + entry["elements"]]))
            first += entry["points"]
            elements += entry["elements"]
        return out

    @property
    def content_hash(self):
        return content_hash(self)


def _canonical_settings(settings):
    """The settings as the one JSON text that is hashed and stored (sorted keys, no spaces)."""
    return json.dumps(settings, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _hash_array(digest, name, array):
    little = array.astype(array.dtype.newbyteorder("<"), copy=False)
    digest.update(f"{name}:{little.dtype.str}:{list(little.shape)};".encode())
    digest.update(np.ascontiguousarray(little).tobytes())


def content_hash(job):
    """sha256 hex digest of the format, the ARRAY_FIELDS in order, the per-point arrays by
    name, then the canonical settings JSON: the same job gives the same hash on any machine."""
    digest = hashlib.sha256(f"shprt-job:{JOB_FORMAT};".encode())
    for name, _, _ in ARRAY_FIELDS:
        _hash_array(digest, name, getattr(job, name))
    for name, array in sorted(job.point_arrays.items()):
        _hash_array(digest, POINT_ARRAY_PREFIX + name, array)
    digest.update(_canonical_settings(job.settings).encode())
    return digest.hexdigest()


def write_npz_whole(path, arrays):
    """np.savez ``arrays`` to ``path`` whole or not at all (a temporary file renamed into place)."""
    path = os.path.abspath(path)
    directory = os.path.dirname(path)
    os.makedirs(directory, exist_ok=True)
    temporary = os.path.join(directory, f".{os.path.basename(path)}.partial")
    try:
        with open(temporary, "wb") as f:       # a file object: savez would append .npz to a name
            np.savez(f, **arrays)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.remove(temporary)
        raise


def write_job(path, job):
    """Write a BakeJobData as ``path`` (.npz); returns its content hash."""
    digest = content_hash(job)
    arrays = {name: getattr(job, name) for name, _, _ in ARRAY_FIELDS}
    arrays.update({POINT_ARRAY_PREFIX + k: v for k, v in job.point_arrays.items()})
    arrays["format"] = np.array(JOB_FORMAT, dtype=np.int64)
    arrays["kind"] = np.array("shprt-job")
    arrays["settings"] = np.array(_canonical_settings(job.settings))
    arrays["content_hash"] = np.array(digest)
    write_npz_whole(path, arrays)
    return digest


def load_npz(path, kind, what):
    """{name: array} of an .npz of ``kind`` ('shprt-job', 'shprt-part'), read fully, no pickles.

    Every failure is a JobFileError naming the file: missing, not a zip, truncated,
    a member that does not decompress, pickled contents, the wrong kind or format.
    """
    if not os.path.isfile(path):
        raise JobFileError(f"{what} '{path}' not found")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError, zipfile.LargeZipFile) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise JobFileError(f"{what} '{path}' is damaged or not a shprt file (truncated or corrupt: {reason})") from None
    except Exception as error:        # zlib.error and friends from a corrupt member
        raise JobFileError(f"{what} '{path}' is damaged: {type(error).__name__}: {error}") from None
    found = str(arrays["kind"]) if "kind" in arrays and arrays["kind"].dtype.kind == "U" else None
    if found != kind:
        raise JobFileError(f"{what} '{path}' is not a {kind} file" + (f" (it is a {found})" if found else ""))
    version = int(arrays["format"]) if "format" in arrays and arrays["format"].shape == () else None
    if version != JOB_FORMAT:
        raise JobFileError(f"{what} '{path}' has format version {version}; this shprt reads version {JOB_FORMAT}")
    return arrays


def read_job(path):
    """The BakeJobData of a job file, checked against its content hash (JobFileError otherwise)."""
    arrays = load_npz(path, "shprt-job", "job file")
    try:
        settings = json.loads(str(arrays["settings"]))
        fields = {name: arrays[name] for name, _, _ in ARRAY_FIELDS}
        point_arrays = {name: arrays[POINT_ARRAY_PREFIX + name] for name in settings.get("point_arrays", [])}
        job = BakeJobData(settings=settings, point_arrays=point_arrays, **fields)
        stored = str(arrays["content_hash"])
    except (KeyError, ValueError, TypeError) as error:
        raise JobFileError(f"job file '{path}' is incomplete or inconsistent: {error}") from None
    if job.content_hash != stored:
        raise JobFileError(f"job file '{path}' does not match its content hash (changed or corrupt after it "
                           f"was written)")
    return job
