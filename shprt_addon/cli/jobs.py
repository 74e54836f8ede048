"""The command line's bakes beyond one machine (issue 19; docs/DISTRIBUTED.md).

``bake ... --export-job JOB.npz`` (the tracing as a job file), ``bake ... --cluster
local:N | tcp://HOST:PORT`` (traced on Dask distributed), ``trace JOB.npz --range A:B
--out PART.npz`` (numpy and embreex only: nothing here imports bpy on that path) and
``apply-job FILE.blend JOB.npz PART.npz ...``. Outputs go through outputs.py like every
bake's: checked before any work, written all or none.
"""

import argparse
import sys
import time

from .errors import CommandError

#: Commands that run without Blender (a farm worker with numpy and embreex only).
WITHOUT_BLENDER = ("trace",)


def add_bake_flags(bake):
    bake.add_argument("--export-job", metavar="JOB.npz",
                      help="write the bake's tracing as a job file for workers (trace, apply-job) instead of baking")
    bake.add_argument("--cluster", metavar="local:N|tcp://HOST:PORT",
                      help="trace on a Dask cluster: N local worker processes, or a running scheduler "
                           "(needs the distributed package; docs/DISTRIBUTED.md)")


def add_job_commands(commands, add_common):
    trace = commands.add_parser("trace", help="trace a range of a job file's points (numpy and embreex only, no Blender)")
    trace.add_argument("job", metavar="JOB.npz")
    which = trace.add_mutually_exclusive_group(required=True)
    which.add_argument("--range", metavar="START:STOP", help="points START..STOP-1 (a STOP past the end is clamped)")
    which.add_argument("--chunk", metavar="K/N", help="the K-th (from 1) of N equal ranges")
    trace.add_argument("--out", metavar="PART.npz", required=True, help="the part file to write")
    trace.add_argument("--workers", type=int, default=None, help="tracing threads (default: CPU count)")
    add_common(trace)
    apply = commands.add_parser("apply-job", help="write traced parts of a job into the .blend it was made from")
    apply.add_argument("blend", metavar="FILE.blend")
    apply.add_argument("job", metavar="JOB.npz")
    apply.add_argument("parts", metavar="PART.npz", nargs="+")
    apply.add_argument("--save", metavar="OUT.blend", help="save the baked scene here")
    apply.add_argument("--gltf", metavar="OUT.glb", help="export the baked scene as glTF binary (.glb) or .gltf")
    apply.add_argument("--no-ao-colour", action="store_true", help="glTF: do not write the AO as COLOR_0")
    apply.add_argument("--report", metavar="OUT.json", help="write the bake report as JSON")
    add_common(apply)


def elsewhere(args):
    """Whether this bake's rays are traced elsewhere (--export-job or --cluster)."""
    return bool(getattr(args, "export_job", None) or getattr(args, "cluster", None))


def _check_flags(args):
    """Refuse what a job cannot carry; connect to the cluster before any work (its DaskCluster or None)."""
    from ..farm.dask_driver import ClusterError, DaskCluster
    if args.export_job:
        given = [flag for flag, value in (("--save", args.save), ("--gltf", args.gltf), ("--report", args.report),
                                          ("--cluster", args.cluster)) if value]
        if given:
            raise CommandError(f"--export-job only writes the job (trace and apply-job bake it); drop {', '.join(given)}")
    flag = "--export-job" if args.export_job else "--cluster"
    if args.target_error is not None:
        raise CommandError(f"--target-error runs a pilot bake here: it cannot be combined with {flag}")
    if getattr(args, "target", "vertices") != "vertices":
        raise CommandError(f"{flag} carries vertex bakes only; --target {args.target} is baked here")
    if args.fit != "point":
        raise CommandError(f"{flag} carries the point fit only; --fit {args.fit} traces its own samples here")
    if args.surface_error is not None:
        raise CommandError(f"--surface-error traces its reference here: it cannot be combined with {flag}")
    if args.export_job and getattr(args, "light_centre", "group") != "group":
        raise CommandError("--export-job carries the group's light only; --light-centre object needs a bake here "
                           "or --cluster")
    if not args.cluster:
        return None
    try:
        return DaskCluster(args.cluster)
    except ClusterError as error:
        raise CommandError(str(error)) from None


def run_bake_elsewhere(args, settings, compression):
    """bake --export-job / --cluster (run_bake's flow, with the tracing done by workers)."""
    from . import Outputs, Progress, _commit, _plan_bake_outputs, _print_notes, _read_bake_inputs, bake_inputs
    cluster = _check_flags(args)
    progress = Progress(args.quiet)
    try:
        with Outputs(bake_inputs(args)) as outputs:
            _plan_bake_outputs(outputs, args)
            if args.export_job:
                outputs.plan("--export-job", args.export_job)
            inputs = _read_bake_inputs(args, progress)
            if args.export_job:
                _export(outputs, args, settings, compression, inputs, progress)
            else:
                _bake_on_cluster(outputs, cluster, args, settings, compression, inputs, progress)
            _commit(outputs, progress)
    finally:
        if cluster is not None:
            cluster.close()
    return 0


def _reading(args, occluder_scope, occluders, progress):
    from ..blender.bake.remote_bake import SceneReading
    from . import _bounce_options
    bounces, albedo = _bounce_options(args)
    return SceneReading(occluders, occluder_scope, args.make_single_user, args.apply_modifiers, window=args.window,
                        denoise=args.denoise, stage=progress.stage, lights=args.lights, hdri=args.hdri,
                        bounces=bounces, albedo=albedo, traversal=args.traversal)


def _prepare_here(reading, objects, settings, compression, light):
    """The BakeJob of rows traced elsewhere (a cluster's or apply-job's parts), finished on this machine;
    the scene's bad input as a CommandError."""
    import bpy
    from ..blender.scene.bake_inputs import BakeInputError
    try:
        return reading.prepare(objects, bpy.context.evaluated_depsgraph_get(), settings, compression, light,
                               trace_here=True)
    except BakeInputError as error:
        raise CommandError(str(error)) from None


def _export(outputs, args, settings, compression, inputs, progress):
    import bpy
    from ..blender.bake.remote_bake import export_job
    from ..blender.scene.bake_inputs import BakeInputError
    from ..core.job.job_file import write_job
    from . import _print_notes
    scene, objects, occluder_scope, occluders, light, light_origin, _ = inputs
    try:
        data, notes = export_job(_reading(args, occluder_scope, occluders, progress), objects,
                                 bpy.context.evaluated_depsgraph_get(), settings, compression, light, light_origin)
    except BakeInputError as error:
        raise CommandError(str(error)) from None
    _print_notes(notes)
    digest = write_job(outputs.staging_path("--export-job"), data)
    print(f"shprt: job: {len(data.objects)} object(s), {data.point_count:,} points, "
          f"{data.occluder_triangles.shape[0]:,} triangles, {settings.rays} rays per point (hash {digest[:12]})")


def _finish_traced(job, rows, backend, scene, progress, back_hit=None):
    """run_traced, the bake's light on the scene, finish (discarding the repairs on any failure).
    back_hit : a bounce job's merged back-face hits (the gather runs here, on this machine)."""
    from . import _run_job
    return _run_job(job, progress, scene, trace=lambda: job.run_traced(rows, backend, back_hit))


def _keep(outputs, scene, args, job, result, compression, light_origin, light_sources, progress=None):
    from . import _bake_report, _object_lights, _print_notes, _write_bake_outputs
    _print_notes(result.notes)
    print(f"shprt: baked {len(result.objects)} object(s), {result.rays:,} rays in {result.seconds:.2f} s "
          f"({result.rays / max(result.seconds, 1e-9) / 1e6:.2f} M rays/s, {result.backend})")
    if progress is not None and result.stages:
        progress.stage_times(result.stages)
    _write_bake_outputs(outputs, scene, args, _bake_report(args, job, result, compression, light_origin,
                                                            light_sources, _object_lights(scene, args, job, result)))


def _bake_on_cluster(outputs, cluster, args, settings, compression, inputs, progress):
    from ..farm.dask_driver import ClusterError
    scene, objects, occluder_scope, occluders, light, light_origin, light_sources = inputs
    reading = _reading(args, occluder_scope, occluders, progress)
    job = _prepare_here(reading, objects, settings, compression, light)
    try:
        data = reading.describe(job, light, light_origin)
        progress.stage(f"tracing {job.rays:,} rays on {args.cluster}")
        rows, backend = cluster.trace(data, progress=lambda done, total: progress.rays(done, total, settings.rays))
    except BaseException as error:
        job.discard()
        progress.close()
        if isinstance(error, ClusterError):
            raise CommandError(str(error)) from None
        raise
    result = _finish_traced(job, rows, backend, scene, progress, cluster.back_hit)
    _keep(outputs, scene, args, job, result, compression, light_origin, light_sources, progress)


def run_trace(args):
    """``trace``: numpy and embreex only; no bpy is imported on this path."""
    from ..core.job.job_file import JobFileError, read_job
    from ..core.job.parts import parse_chunk, parse_range, write_part
    from ..farm.trace_range import WorkerError, job_traversal, trace_range
    from .outputs import check_not_an_input, check_output_path
    if args.workers is not None and args.workers < 1:
        raise CommandError(f"--workers must be at least 1, got {args.workers}")
    check_not_an_input("--out", args.out, check_output_path("--out", args.out), [("JOB.npz", args.job)])
    try:
        job = read_job(args.job)
        job_traversal(job)          # a name this shprt does not know: refused before any tracing
    except JobFileError as error:
        raise CommandError(str(error)) from None
    except WorkerError as error:
        raise CommandError(f"job file '{args.job}': {error}") from None
    try:
        start, stop = (parse_range(args.range, job.point_count) if args.range else
                       parse_chunk(args.chunk, job.point_count))
    except ValueError as error:
        raise CommandError(str(error)) from None
    began = time.perf_counter()
    try:
        part = trace_range(job, start, stop, workers=args.workers)
    except WorkerError as error:
        raise CommandError(str(error)) from None
    seconds = time.perf_counter() - began
    try:
        write_part(args.out, part)
    except OSError as error:
        raise CommandError(f"--out '{args.out}' cannot be written: {error.strerror or error}") from None
    rays = (stop - start) * job.settings["transfer"]["rays"]
    print(f"shprt: traced points {start}:{stop} of {job.point_count} ({rays:,} rays in {seconds:.2f} s, "
          f"{part.backend}) to '{args.out}'")
    return 0


def run_apply_job(args):
    import bpy
    from ..blender.scene.bake_inputs import BakeInputError
    from ..core.bake.transfer import TransferSettings
    from ..core.codec.compression import CompressionSettings
    from ..core.job.job_file import JobFileError, read_job
    from ..core.job.parts import merge_back_hits, merge_parts, read_part
    from ..blender.bake.remote_bake import apply_rows
    from ..farm.trace_range import WorkerError, job_traversal
    from . import Outputs, Progress, _bake_light, _commit, _open_blend, check_gltf_output
    try:
        data = read_job(args.job)
        parts = [read_part(path) for path in args.parts]
        rows = merge_parts(data, parts)
        back_hit = merge_back_hits(data, parts)
        traversal = job_traversal(data)         # a bounce job's gather runs here, traced as the workers did
    except JobFileError as error:
        raise CommandError(str(error)) from None
    except WorkerError as error:
        raise CommandError(f"job file '{args.job}': {error}") from None
    settings = TransferSettings(**data.settings["transfer"])
    compression = CompressionSettings(**data.settings["compression"])
    bake = data.settings["bake"]
    progress = Progress(args.quiet)
    # The bake's own flags, as the job recorded them, for the report and the light.
    baked = argparse.Namespace(**vars(args), bands=settings.bands, rays=settings.rays, sampler=settings.sampler,
                               seed=settings.seed, method=compression.method, budget=compression.budget,
                               quantizer=compression.quantizer, window=bake.get("window"), fit="point",
                               denoise=bool(bake.get("denoise")), lights=bake.get("lights", "all"),
                               hdri=bake.get("hdri"), scene=None, objects=None, target_error=None,
                               make_single_user=bake["make_single_user"], apply_modifiers=bake["apply_modifiers"],
                               target="vertices", traversal=traversal, **_job_bounces(data))
    inputs = ([("FILE.blend", args.blend), ("JOB.npz", args.job)] + [("PART.npz", part) for part in args.parts]
              + [("--hdri (of the job)", bake.get("hdri"))])
    with Outputs(inputs) as outputs:
        if not (args.save or args.gltf or args.report):
            raise CommandError("apply-job keeps nothing without an output: give --save, --gltf or --report")
        if baked.gltf:
            check_gltf_output("--gltf", baked.gltf)
        for flag in ("--save", "--gltf", "--report"):
            path = getattr(baked, flag[2:])
            if path:
                outputs.plan(flag, path, may_replace=("FILE.blend",) if flag == "--save" else ())   # in place
        progress.stage(f"reading '{args.blend}'")
        scene = _open_blend(args.blend)
        if bpy.context.mode.startswith('EDIT'):          # as bake: a file saved in Edit Mode opens in it
            bpy.ops.object.mode_set(mode='OBJECT')
        objects = []
        for entry in data.objects:
            obj = bpy.data.objects.get(entry["name"])
            if obj is None or obj.name not in scene.objects:
                raise CommandError(f"object '{entry['name']}' of job '{args.job}' is not in '{args.blend}'")
            objects.append(obj)
        occluders = None
        if bake["occluders"]:
            occluders = bpy.data.collections.get(bake["occluders"])
            if occluders is None:
                raise CommandError(f"occluder collection '{bake['occluders']}' of job '{args.job}' is not in "
                                   f"'{args.blend}'")
        light_sources = _job_light_on_scene(scene, baked, objects, data, _bake_light)
        reading = _reading(baked, bake["occluder_scope"], occluders, progress)
        light = data.light if data.light.shape[0] else None
        job = _prepare_here(reading, objects, settings, compression, light)
        try:
            apply_rows(job, data, args.blend)
        except BakeInputError as error:
            job.discard()
            progress.close()
            raise CommandError(str(error)) from None
        backend = "+".join(sorted({p.backend for p in parts}))
        result = _finish_traced(job, rows, backend, scene, progress, back_hit)
        exported = list(data.settings.get("notes", []))      # the scene's notes, found again here: once each
        result.notes = exported + [note for note in result.notes if note not in exported]
        _keep(outputs, scene, baked, job, result, compression, data.settings.get("light_source"), light_sources,
              progress)
        _commit(outputs, progress)
    return 0


def _job_bounces(data):
    """The bake flags --bounces, --bounce-tolerance and --albedo as a job recorded them."""
    bounces = data.bounces or {}
    albedo = bounces.get("albedo")
    return {"bounces": int(bounces.get("bounces", 0)), "bounce_tolerance": float(bounces.get("tolerance", 0.0)),
            "albedo": None if albedo is None else ",".join(repr(float(a)) for a in albedo)}


def _job_light_on_scene(scene, baked, objects, data, world_light):
    """Store the bake's light on the scene as bake does (the world or --hdri and the selected lights,
    projected again from this .blend); returns the light sources for the report. Where that cannot be
    done here (an --hdri file that is not on this machine), the job's total light is stored instead."""
    import os
    from ..blender.scene.command_lights import bake_light
    from ..blender.scene.light_store import store_light, store_light_sources
    if baked.hdri and not os.path.isfile(baked.hdri):
        if data.light.shape[0]:
            store_light(scene, data.light, data.settings.get("light_source") or "")
            store_light_sources(scene, [])
        return []
    try:
        from . import _print_notes
        _, _, sources = bake_light(scene, baked, objects, world_light, note=lambda line: _print_notes([line]))
    except ValueError as error:
        raise CommandError(str(error)) from None
    return sources
