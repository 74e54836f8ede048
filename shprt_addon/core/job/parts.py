"""Ranges of a job's sample points, the part files workers write, and their merge. No bpy use.

A part holds the transfer rows of points [start, stop) of one job, with the job's
content hash. The bake's random numbers hash (seed, global point index) and its
sums over rays are exact (core/bake/transfer.py), so rows traced in any ranges, on
any machines, in any order, merge into exactly the rows of one whole bake.
"""

import hashlib
import os

import numpy as np

from .job_file import JOB_FORMAT, JobFileError, load_npz, write_npz_whole


def parse_range(text, count):
    """(start, stop) of 'START:STOP' over ``count`` points; STOP past the end is clamped.

    ValueError (one line) for anything else: not two whole numbers, negative, empty,
    or starting at or past the end.
    """
    pieces = str(text).split(":")
    try:
        if len(pieces) != 2:
            raise ValueError
        start, stop = int(pieces[0]), int(pieces[1])
    except ValueError:
        raise ValueError(f"--range must be START:STOP (whole numbers), got {text!r}") from None
    if start < 0 or stop <= start:
        raise ValueError(f"--range {text} is empty or negative: START must be >= 0 and below STOP")
    if start >= count:
        raise ValueError(f"--range {text} starts past the job's last point (it has {count} points, 0:{count})")
    return start, min(stop, count)


def chunk_bounds(k, n, count):
    """(start, stop) of the k-th (from 1) of n near-equal ranges of ``count`` points (the first
    count % n ranges hold one more). May be empty when n > count."""
    base, extra = divmod(count, n)
    start = (k - 1) * base + min(k - 1, extra)
    return start, start + base + (1 if k <= extra else 0)


def parse_chunk(text, count):
    """(start, stop) of 'K/N': the K-th (K from 1) of N equal ranges. ValueError when malformed,
    K outside 1..N, or the chunk holds no points (N above the point count)."""
    pieces = str(text).split("/")
    try:
        if len(pieces) != 2:
            raise ValueError
        k, n = int(pieces[0]), int(pieces[1])
    except ValueError:
        raise ValueError(f"--chunk must be K/N (whole numbers, K from 1), got {text!r}") from None
    if n < 1 or not 1 <= k <= n:
        raise ValueError(f"--chunk {text}: K must be from 1 to N and N at least 1")
    start, stop = chunk_bounds(k, n, count)
    if stop <= start:
        raise ValueError(f"--chunk {text} holds no points: the job has only {count} points")
    return start, stop


def split_ranges(count, pieces):
    """[(start, stop)] of ``pieces`` near-equal, non-empty ranges covering [0, count)."""
    pieces = max(1, min(pieces, count))
    return [chunk_bounds(k, pieces, count) for k in range(1, pieces + 1)]


def _part_hash(job_hash, start, stop, rows, back_hit=None):
    digest = hashlib.sha256(f"shprt-part:{JOB_FORMAT}:{job_hash}:{start}:{stop}:{rows.dtype.str}:"
                            f"{list(rows.shape)};".encode())
    digest.update(np.ascontiguousarray(rows).tobytes())
    if back_hit is not None:          # a bounce job's part (a part without them hashes as before)
        digest.update(f"back_hit:{list(back_hit.shape)};".encode())
        digest.update(np.ascontiguousarray(back_hit, dtype=np.int64).tobytes())
    return digest.hexdigest()


class Part:
    """Traced rows of one range of a job.

    job_hash : str, the job's content hash. start, stop : int, the points [start, stop).
    rows : (stop - start, bands**2) float64 transfer, Blender world frame.
    backend : str, the occlusion back end that traced them. source : where it came from (a file name).
    """

    def __init__(self, job_hash, start, stop, rows, backend, source="part", back_hit=None):
        self.job_hash, self.start, self.stop = job_hash, int(start), int(stop)
        self.rows = np.ascontiguousarray(rows, dtype=np.float64)
        self.backend, self.source = backend, source
        #: A bounce job's part: (h,) int64 sorted ids of the triangles its rays hit from behind.
        self.back_hit = None if back_hit is None else np.ascontiguousarray(back_hit, dtype=np.int64)


def write_part(path, part):
    arrays = {
        "kind": np.array("shprt-part"),
        "format": np.array(JOB_FORMAT, dtype=np.int64),
        "job_hash": np.array(part.job_hash),
        "range": np.array([part.start, part.stop], dtype=np.int64),
        "rows": part.rows,
        "backend": np.array(part.backend),
        "part_hash": np.array(_part_hash(part.job_hash, part.start, part.stop, part.rows, part.back_hit)),
    }
    if part.back_hit is not None:
        arrays["back_hit"] = part.back_hit
    write_npz_whole(path, arrays)


def read_part(path):
    """The Part of a part file, checked against its own hash (JobFileError otherwise)."""
    arrays = load_npz(path, "shprt-part", "part file")
    try:
        start, stop = (int(x) for x in arrays["range"])
        part = Part(str(arrays["job_hash"]), start, stop, arrays["rows"], str(arrays["backend"]), path,
                    arrays.get("back_hit"))
        stored = str(arrays["part_hash"])
    except (KeyError, ValueError, TypeError) as error:
        raise JobFileError(f"part file '{path}' is incomplete: {error}") from None
    if _part_hash(part.job_hash, start, stop, part.rows, part.back_hit) != stored:
        raise JobFileError(f"part file '{path}' does not match its hash (changed or corrupt after it was written)")
    return part


def _named(part):
    return f"'{os.path.basename(part.source)}' (points {part.start}:{part.stop})"


def merge_parts(job, parts):
    """(n, bands**2) float64 rows of the whole job from parts in any order.

    Raises JobFileError naming the part when a part belongs to another job, has rows
    of the wrong shape, overlaps another, or when points are left uncovered (a gap,
    named by its range).
    """
    job_hash = job.content_hash
    width = job.settings["transfer"]["bands"] ** 2
    count = job.point_count
    for part in parts:
        if part.job_hash != job_hash:
            raise JobFileError(f"part {_named(part)} belongs to another job (hash {part.job_hash[:12]}..., "
                               f"this job is {job_hash[:12]}...)")
        if not 0 <= part.start < part.stop <= count or part.rows.shape != (part.stop - part.start, width):
            raise JobFileError(f"part {_named(part)} has rows of shape {part.rows.shape}, not "
                               f"({part.stop - part.start}, {width}) within the job's {count} points")
    ordered = sorted(parts, key=lambda p: (p.start, p.stop))
    out = np.empty((count, width), dtype=np.float64)
    covered = 0
    for previous, part in zip([None] + ordered[:-1], ordered):
        if part.start < covered:
            raise JobFileError(f"parts {_named(previous)} and {_named(part)} overlap: each point must be "
                               f"traced exactly once")
        if part.start > covered:
            raise JobFileError(f"no part covers points {covered}:{part.start} (a gap"
                               f"{' before ' + _named(part) if part else ''})")
        out[part.start:part.stop] = part.rows
        covered = part.stop
    if covered < count:
        raise JobFileError(f"no part covers points {covered}:{count} (a gap at the end of the job's {count} points)")
    if not np.all(np.isfinite(out)):
        raise JobFileError("the parts hold NaN or Inf transfer values")
    return out


def merge_back_hits(job, parts):
    """A bounce job's sorted int64 ids of the triangles any part's rays hit from behind (None for a
    job without bounces); JobFileError naming a part of a bounce job that has none."""
    if not job.bounces:
        return None
    missing = [p for p in parts if p.back_hit is None]
    if missing:
        raise JobFileError(f"part {_named(missing[0])} has no back-face hits: it was not traced for this bounce job")
    return np.unique(np.concatenate([p.back_hit for p in parts] + [np.zeros(0, np.int64)]))
