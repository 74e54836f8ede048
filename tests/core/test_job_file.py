"""Job and part files: written and read back whole, refused with one clear line when they are not.

The reference for a job read back is the job itself, field by field (every array with
its dtype and bits, the settings as data); the content hash must move when any one
field moves by one unit in its last place.
"""

import os
import zipfile

import numpy as np
import pytest

from shprt_addon.core.job.job_file import (ARRAY_FIELDS, JOB_FORMAT, BakeJobData, JobFileError, read_job,
                                           write_job)
from shprt_addon.core.job.parts import (Part, chunk_bounds, merge_parts, parse_chunk, parse_range, read_part,
                                        split_ranges, write_part)
from job_scenes import small_job


def assert_same_job(a, b):
    """The slow obvious comparison: every array field's dtype, shape and bits, and the settings as data."""
    for name, _, _ in ARRAY_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name
    assert sorted(a.point_arrays) == sorted(b.point_arrays)
    for name in a.point_arrays:
        assert a.point_arrays[name].tobytes() == b.point_arrays[name].tobytes()
    assert a.settings == b.settings


def test_a_job_written_and_read_back_equals_itself(tmp_path):
    job = small_job()
    path = str(tmp_path / "job.npz")
    digest = write_job(path, job)
    back = read_job(path)
    assert_same_job(job, back)
    assert back.content_hash == digest == job.content_hash
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".partial")]


def test_per_point_arrays_travel_with_the_job(tmp_path):
    job = small_job()
    job = BakeJobData(**{name: getattr(job, name) for name, _, _ in ARRAY_FIELDS}, settings=job.settings,
                      point_arrays={"spacing": np.linspace(0.1, 0.2, job.point_count)})
    write_job(str(tmp_path / "job.npz"), job)
    assert_same_job(job, read_job(str(tmp_path / "job.npz")))


def _nudged(job, name):
    """The job with one element of one array field moved by one ulp (or one, for integers)."""
    fields = {n: getattr(job, n).copy() for n, _, _ in ARRAY_FIELDS}
    flat = fields[name].reshape(-1)
    flat[-1] = np.nextafter(flat[-1], np.inf) if flat.dtype.kind == "f" else flat[-1] + 1
    return BakeJobData(**fields, settings=job.settings)


@pytest.mark.parametrize("name", [n for n, _, _ in ARRAY_FIELDS])
def test_the_hash_sees_one_ulp_in_any_field(name):
    job = small_job()
    assert _nudged(job, name).content_hash != job.content_hash


def test_the_hash_sees_the_settings_and_is_reproducible():
    assert small_job().content_hash == small_job().content_hash
    assert small_job(seed=4).content_hash != small_job().content_hash


def _one_line(error):
    text = str(error.value)
    assert "\n" not in text
    return text


def test_a_truncated_job_is_refused(tmp_path):
    path = str(tmp_path / "job.npz")
    write_job(path, small_job())
    data = open(path, "rb").read()
    open(path, "wb").write(data[:len(data) // 2])
    with pytest.raises(JobFileError) as error:
        read_job(path)
    assert "job.npz" in _one_line(error) and "damaged" in str(error.value)


def test_a_corrupt_job_is_refused(tmp_path):
    """Bytes flipped inside the stored points: the zip's CRC or the content hash catches it."""
    path = str(tmp_path / "job.npz")
    write_job(path, small_job())
    data = bytearray(open(path, "rb").read())
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo("points.npy")
    at = info.header_offset + 30 + len(info.filename) + 200
    data[at] ^= 0xFF
    open(path, "wb").write(bytes(data))
    with pytest.raises(JobFileError) as error:
        read_job(path)
    assert "job.npz" in _one_line(error)


def _rewrite(path, **changes):
    with np.load(path) as archive:
        arrays = {name: archive[name] for name in archive.files}
    arrays.update(changes)
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def test_a_wrong_version_is_refused(tmp_path):
    path = str(tmp_path / "job.npz")
    write_job(path, small_job())
    _rewrite(path, format=np.array(JOB_FORMAT + 1))
    with pytest.raises(JobFileError) as error:
        read_job(path)
    assert f"format version {JOB_FORMAT + 1}" in _one_line(error)


def test_a_hash_mismatch_is_refused(tmp_path):
    """A job whose points were changed after writing (a valid archive) no longer matches its hash."""
    path = str(tmp_path / "job.npz")
    job = small_job()
    write_job(path, job)
    _rewrite(path, points=job.points + 1e-9)
    with pytest.raises(JobFileError) as error:
        read_job(path)
    assert "content hash" in _one_line(error)


def test_a_pickled_job_is_refused(tmp_path):
    """An object array needs a pickle to load: never loaded (allow_pickle=False)."""
    path = str(tmp_path / "job.npz")
    write_job(path, small_job())
    _rewrite(path, settings=np.array([{"evil": 1}], dtype=object))
    with pytest.raises(JobFileError) as error:
        read_job(path)
    _one_line(error)


def test_a_part_is_not_a_job_and_a_missing_file_is_named(tmp_path):
    job = small_job()
    write_part(str(tmp_path / "part.npz"), Part(job.content_hash, 0, 2, np.zeros((2, 9)), "embree"))
    with pytest.raises(JobFileError, match="not a shprt-job file"):
        read_job(str(tmp_path / "part.npz"))
    with pytest.raises(JobFileError, match="nothere.npz' not found"):
        read_job(str(tmp_path / "nothere.npz"))


def test_a_corrupt_part_is_refused(tmp_path):
    job = small_job()
    path = str(tmp_path / "part.npz")
    write_part(path, Part(job.content_hash, 0, 2, np.ones((2, 9)), "embree"))
    assert np.array_equal(read_part(path).rows, np.ones((2, 9)))
    _rewrite(path, rows=np.full((2, 9), 2.0))
    with pytest.raises(JobFileError, match="does not match its hash"):
        read_part(path)
    data = open(path, "rb").read()
    open(path, "wb").write(data[:-40])
    with pytest.raises(JobFileError, match="damaged"):
        read_part(path)


@pytest.mark.parametrize("text, expected", [("0:10", (0, 10)), ("5:7", (5, 7)), ("90:1000", (90, 100))])
def test_ranges_and_a_stop_past_the_end_clamped(text, expected):
    assert parse_range(text, 100) == expected


@pytest.mark.parametrize("text", ["5", "a:b", "7:7", "8:3", "-1:4", "100:200", "1:2:3"])
def test_bad_ranges_are_refused(text):
    with pytest.raises(ValueError) as error:
        parse_range(text, 100)
    assert "--range" in str(error.value)


@pytest.mark.parametrize("text", ["0/3", "4/3", "1/0", "x/2", "3", "101/101"])
def test_bad_chunks_are_refused(text):
    with pytest.raises(ValueError, match="--chunk"):
        parse_chunk(text, 100)


@pytest.mark.parametrize("count, n", [(100, 1), (100, 3), (7, 7), (10, 4), (1, 1)])
def test_chunks_tile_the_points(count, n):
    bounds = [chunk_bounds(k, n, count) for k in range(1, n + 1)]
    assert bounds[0][0] == 0 and bounds[-1][1] == count
    assert all(a[1] == b[0] for a, b in zip(bounds, bounds[1:]))
    assert max(b - a for a, b in bounds) - min(b - a for a, b in bounds) <= 1
    assert split_ranges(count, n) == bounds


def _parts(job, cuts):
    rows = np.arange(job.point_count * 9, dtype=np.float64).reshape(-1, 9)
    return rows, [Part(job.content_hash, a, b, rows[a:b], "embree", f"p{a}.npz") for a, b in cuts]


def test_parts_merge_in_any_order():
    job = small_job()
    n = job.point_count
    rows, parts = _parts(job, [(0, 10), (10, 11), (11, n)])
    for order in ([0, 1, 2], [2, 0, 1], [1, 2, 0]):
        assert np.array_equal(merge_parts(job, [parts[i] for i in order]), rows)


def test_a_part_of_another_job_an_overlap_and_a_gap_are_refused_by_name():
    job = small_job()
    n = job.point_count
    _, parts = _parts(job, [(0, 10), (10, n)])
    other = Part(small_job(seed=9).content_hash, 10, n, parts[1].rows, "embree", "other.npz")
    with pytest.raises(JobFileError, match="'other.npz'.*another job"):
        merge_parts(job, [parts[0], other])
    _, overlapping = _parts(job, [(0, 12), (10, n)])
    with pytest.raises(JobFileError, match="'p0.npz'.*'p10.npz'.*overlap"):
        merge_parts(job, overlapping)
    with pytest.raises(JobFileError, match=f"points 10:{n}"):
        merge_parts(job, parts[:1])
    with pytest.raises(JobFileError, match="points 0:10"):
        merge_parts(job, parts[1:])


def _bounce_job():
    """small_job with bounces: its box's points counted as the occluders' gather points."""
    job = small_job()
    settings = dict(job.settings, objects=job.settings["objects"][:1],
                    bounces={"bounces": 2, "tolerance": 0.0, "albedo": None,
                             "occluder_points": job.settings["objects"][1]["points"]})
    return BakeJobData(job.occluder_vertices, job.occluder_triangles, job.points, job.normals,
                       job.element_to_point[:job.settings["objects"][0]["elements"]], job.light, settings)


def test_a_bounce_jobs_parts_carry_their_back_face_hits_in_their_hash(tmp_path):
    """A bounce job counts the occluders' points; trace_range's parts hold the triangles hit from behind,
    which write, read and merge (their union); a part without them, or with them changed, is refused."""
    from shprt_addon.core.job.parts import merge_back_hits
    from shprt_addon.farm.trace_range import trace_range
    job = _bounce_job()
    assert job.occluder_points == job.point_count - job.objects[0]["points"] > 0
    count = job.point_count
    parts = [trace_range(job, a, b, workers=1) for a, b in ((0, count // 2), (count // 2, count))]
    assert all(p.back_hit is not None for p in parts)
    for k, part in enumerate(parts):
        write_part(tmp_path / f"p{k}.npz", part)
    back = [read_part(str(tmp_path / f"p{k}.npz")) for k in range(2)]
    assert np.array_equal(merge_back_hits(job, back), np.unique(np.concatenate([p.back_hit for p in parts])))
    assert merge_back_hits(small_job(), back) is None                  # a job without bounces has none
    plain = Part(job.content_hash, 0, count // 2, parts[0].rows, "embree", source="plain.npz")
    with pytest.raises(JobFileError, match="'plain.npz' .* has no back-face hits"):
        merge_back_hits(job, [plain, back[1]])
    with np.load(tmp_path / "p0.npz") as archive:
        arrays = {name: archive[name] for name in archive.files}
    arrays["back_hit"] = np.r_[arrays["back_hit"], 10 ** 6]
    with open(tmp_path / "changed.npz", "wb") as f:
        np.savez(f, **arrays)
    with pytest.raises(JobFileError, match="does not match its hash"):
        read_part(str(tmp_path / "changed.npz"))
