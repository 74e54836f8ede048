"""Operators of the add-on: project the world, bake (modal), clear, export glTF, presets."""

import math

import bpy

from ..scene.light_projection import project_scene_light
from ..scene.light_store import store_light
from ..scene.world_reader import WorldError


class SHPRT_OT_project_world(bpy.types.Operator):
    """Project the scene's world (or the HDRI file in the settings) into SH light coefficients"""

    bl_idname = "shprt.project_world"
    bl_label = "Project World"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        scene = context.scene
        if scene.shprt.light_source == 'HDRI' and not scene.shprt.hdri_path.strip():
            # (the file reader would say "image file '' not found", naming neither a file nor the setting)
            self.report({'ERROR'}, "Light is HDRI File but the HDRI setting is empty: choose an equirect image "
                                   "file, or set Light to World")
            return {'CANCELLED'}
        unsaved = scene.shprt.light_source == 'HDRI' and unsaved_relative_path_error(scene.shprt.hdri_path, "HDRI")
        if unsaved:
            self.report({'ERROR'}, unsaved)
            return {'CANCELLED'}
        try:
            light, windowed, report = project_scene_light(scene)
        except (WorldError, ValueError) as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        low = report["windowed_irradiance_range"]["min_luminance"]
        store_light(scene, windowed, light.origin, low)
        from ..preview.material import update_preview_light
        from ..scene.light_store import stored_light
        update_preview_light(stored_light(scene))      # the total: the world and the scene lights
        for note in light.notes:
            self.report({'WARNING'}, note)
        if low < 0:
            self.report({'WARNING'}, f"the {scene.shprt.bands}-band light rings: its irradiance "
                                     f"goes down to {low:.4g}; try a deringing window")
        self.report({'INFO'}, f"projected {light.origin} to {scene.shprt.bands} bands")
        return {'FINISHED'}



def unsaved_relative_path_error(path, setting):
    """The error line for a path relative to the .blend ('//...') while the .blend is not saved (Blender would
    resolve it against the working folder of its process, wherever that is), naming the setting; else ''."""
    if path.startswith("//") and not bpy.data.filepath:
        return (f"{setting} '{path}' is relative to the .blend file, which is not saved yet: save the file "
                f"first, or choose an absolute path")
    return ""


def scene_settings(scene):
    """(TransferSettings, CompressionSettings) from ``scene.shprt``; ValueError for bad values."""
    from ...core.codec.compression import CompressionSettings
    from ...core.bake.transfer import TransferSettings
    s = scene.shprt
    transfer = TransferSettings(bands=s.bands, rays=s.rays, sampler=s.sampler.lower(), seed=s.seed)
    method = {'FLOAT': "float", 'AUTO': "auto"}.get(s.method, s.method)
    compression = CompressionSettings(method, s.quantizer.lower(), int(s.budget), rgb_codec=s.rgb_codec.lower())
    compression.check_bands(s.bands)
    return transfer, compression


def bake_summary(result):
    """One report line: objects, rays, time, rays/s and, for a quantized method, the worst error figures."""
    line = (f"baked {len(result.objects)} object(s): {result.rays:,} rays in {result.seconds:.2f} s "
            f"({result.rays / max(result.seconds, 1e-9) / 1e6:.2f} M rays/s, {result.backend})")
    quantized = [o for o in result.objects if o.errors]
    if quantized:
        psnr = min(o.errors["coefficient_psnr"] for o in quantized)
        # An exact code (every coefficient on a level: a 1-band bake, a lone open plane) has PSNR inf;
        # the panel says "Exact" for it, and so does this line.
        line += f"; coefficient PSNR >= {psnr:.1f} dB" if math.isfinite(psnr) else "; codes exact"
        shaded = [o.errors["shaded_rms_percent"] for o in quantized if o.errors["shaded_rms_percent"] is not None]
        if shaded:
            line += f", shaded RMS <= {max(shaded):.2f}%"
    return line


def surface_options(settings):
    """(core FitSettings, denoise) from the panel's Fit and Denoise; ValueError naming the settings for a
    combination the bake refuses (as the command line refuses it)."""
    from ...core.bake.fit_bake import FitSettings
    fit = settings.fit.lower()
    if fit != "point":
        if settings.bake_target == 'TEXELS':
            raise ValueError("Fit Least Squares works with Bake Into: Vertices only (texels are traced where they are)")
        if settings.denoise:
            raise ValueError("Denoise filters the point fit; Fit Least Squares already fits over many samples: "
                             "turn one of them off")
        if settings.cluster.strip():
            raise ValueError(f"{CLUSTER_SETTING} traces the point fit only; set Fit to Point, or clear "
                             f"{CLUSTER_SETTING} to fit on this machine")
    return FitSettings(fit), bool(settings.denoise)


def texel_job(context, objects, transfer, compression, make_single_user, apply_modifiers, denoise):
    """The panel's texel bake (Bake Into: Texels) as a TexelBakeJob; ValueError for bad settings.
    denoise : the panel's Denoise, as surface_options checked it."""
    from ..bake.texel_bake import TexelBakeJob
    from ..scene.light_store import stored_light
    from ..scene.texel_images import check_image_folder
    from ...core.texels.texel_settings import TexelSettings
    from ...core.bake.bounces import BounceSettings
    s = context.scene.shprt
    unsaved = unsaved_relative_path_error(s.texel_folder, "Image Folder")
    if unsaved:
        raise ValueError(unsaved)
    texels = TexelSettings(s.texel_width, s.texel_height, s.texel_uv or None, s.texel_samples,
                           None if s.texel_dilate < 0 else s.texel_dilate)
    folder = check_image_folder(bpy.path.abspath(s.texel_folder)) if s.texel_folder else None
    return TexelBakeJob(objects, context.evaluated_depsgraph_get(), transfer, texels, folder,
                        occluder_collection=s.occluders, make_single_user=make_single_user,
                        apply_modifiers=apply_modifiers, compression=compression, light=stored_light(context.scene),
                        occluder_scope=s.occluder_scope.lower(),
                        bounces=BounceSettings(s.bounces, s.bounce_tolerance), traversal=s.traversal.lower(),
                        denoise=denoise)


def target_error_job(scene, job):
    """``job`` baked to the panel's Target Error: a TargetErrorBake that runs the pilot under the stored
    light first. ValueError (and the job discarded) when there is no stored light, or it is black."""
    import numpy as np
    from ..bake.target_error import SETTING, TargetErrorBake
    from ..export.gltf_texel_maps import target_error_bands
    from ..scene.light_store import stored_light
    light = stored_light(scene)
    if light is None or not np.any(light):
        job.discard()
        why = "there is none" if light is None else "it is black"
        raise ValueError(f"{SETTING} needs a stored light to measure the shaded error under, and {why}: "
                         f"Project World first")
    s = scene.shprt
    # The setting is a float32: as typed (0.001, not 0.0010000000474974513) for the pilot and its notes.
    target = float(f"{s.target_error:.6g}")
    # The panel's texel maps are for its Export glTF (which refuses more than 3 bands): the pilot keeps
    # to them, as bake --target-error --gltf does; the Bands setting can still ask for 4 or 5.
    return TargetErrorBake(job, target, np.asarray(light, dtype=np.float64), int(s.seed), s.sampler.lower(),
                           max_bands=target_error_bands(s.bake_target == 'TEXELS', to_gltf=True))


#: How errors name the panel's Cluster setting (scene.shprt.cluster).
CLUSTER_SETTING = "Cluster"


def panel_bake_job(context, make_single_user=False, apply_modifiers=False):
    """The panel's bake of the selected meshes, prepared (main thread): a BakeJob, a TexelBakeJob, or a
    ClusterBake when the Cluster setting is filled in; each has run(progress, should_cancel) for the
    worker thread, then finish() or discard(). BakeInputError, ValueError or ClusterError for bad settings."""
    from ..bake.bake_job import BakeJob
    from ..scene.light_store import stored_light
    transfer, compression = scene_settings(context.scene)
    objects = [o for o in context.selected_objects if o.type == 'MESH']
    settings = context.scene.shprt
    cluster = settings.cluster.strip()
    fit, denoise = surface_options(settings)
    if settings.target_error > 0 and cluster:
        raise ValueError(f"{CLUSTER_SETTING} traces the settings as they are; set Target Error to 0, or clear "
                         f"{CLUSTER_SETTING} to bake to a target error on this machine")
    if settings.target_error > 0 and fit.fit != "point":
        raise ValueError("Target Error chooses rays for the point fit; set Fit to Point or Target Error to 0")
    if settings.bake_target == 'TEXELS':
        if cluster:
            raise ValueError(f"{CLUSTER_SETTING} '{cluster}' traces vertex bakes only: set Bake Into to "
                             f"Vertices, or clear {CLUSTER_SETTING} to bake texels on this machine")
        job = texel_job(context, objects, transfer, compression, make_single_user, apply_modifiers, denoise)
    elif cluster:
        from ...core.bake.bounces import BounceSettings
        from ..bake.remote_bake import ClusterBake, SceneReading
        # The panel's bake reads the scene as a local one does: the stored light as it is (no window
        # applied after tracing), Denoise as set; only where the rays are traced differs.
        # With bounces the workers trace the gather's first pass; the rest runs here (as bake --cluster).
        reading = SceneReading(settings.occluders, settings.occluder_scope.lower(), make_single_user,
                               apply_modifiers, bounces=BounceSettings(settings.bounces, settings.bounce_tolerance),
                               traversal=settings.traversal.lower(), denoise=denoise)
        job = ClusterBake(cluster, reading, objects, context.evaluated_depsgraph_get(), transfer, compression,
                          stored_light(context.scene), settings.light_origin or None, setting=CLUSTER_SETTING)
    else:
        from ...core.bake.bounces import BounceSettings
        job = BakeJob(objects, context.evaluated_depsgraph_get(), transfer, settings.occluders,
                      make_single_user, apply_modifiers, compression=compression,
                      light=stored_light(context.scene), occluder_scope=settings.occluder_scope.lower(),
                      bounces=BounceSettings(settings.bounces, settings.bounce_tolerance),
                      traversal=settings.traversal.lower(), fit=fit, denoise=denoise)
    if settings.target_error > 0:
        job = target_error_job(context.scene, job)
    others = [o.name for o in context.selected_objects
              if o.type != 'MESH' and (o.type != 'EMPTY' or o.instance_type != 'NONE')]
    if others:
        # Only meshes can hold attributes; say what became of the rest of the selection.
        shown = ", ".join(f"'{n}'" for n in others[:3]) + (" ..." if len(others) > 3 else "")
        job.notes.append(f"{len(others)} selected object(s) that are not meshes are not baked ({shown}); "
                         + ("they cast shadows as the scene's objects do, when they render" if settings.occluder_scope == 'SCENE' else
                            "with Shadows From 'Group Only' they cast no shadow: add them to the "
                            "occluder collection"))
    return job


def out_of_memory_message(error, settings):
    """One line for a bake that ran out of memory (numpy's MemoryError says how much it asked for),
    naming the settings that size it: the texel map's Width and Height, or the rays and the selection."""
    asked = str(error).strip().splitlines()[0] if str(error).strip() else "out of memory"
    if settings.bake_target == 'TEXELS':
        lower = (f"Bake Into Texels at {settings.texel_width} x {settings.texel_height} texels: "
                 f"lower Width and Height")
    else:
        lower = f"lower Rays ({settings.rays}) or bake fewer objects at once"
    return f"not enough memory for the bake ({asked}); {lower}; nothing was changed"


#: The command line's words in messages that the scene readers and the core share with it, and what the
#: panel calls the same settings (a panel user has no flags): (pattern, replacement) for re.sub, in order.
PANEL_TERMS = (
    (r"\(or use --apply-modifiers\)", "(or turn on Apply Modifiers in the Bake box)"),
    (r"or --make-single-user\)", "or turn on Make Single User in the Bake box)"),
    (r"\bbake --target vertices\b", "set Bake Into to Vertices"),
    (r"--target vertices\b", "Bake Into Vertices"),
    (r"\(--uv\)", "(the UV Map setting)"),
    (r"--save-images '", "Image Folder '"),
    (r"need --method float\b", "need Method Float"),
    (r"--bands (\d+) or fewer", r"Bands \1 or fewer"),
)


def in_panel_terms(text):
    """A message for the panel's user: the command-line flags it names replaced by the panel's settings."""
    import re
    for pattern, replacement in PANEL_TERMS:
        text = re.sub(pattern, replacement, text)
    return text


class SHPRT_OT_bake(bpy.types.Operator):
    """Bake SH transfer of the selected mesh objects, as one group that shadows itself (ESC cancels)"""

    bl_idname = "shprt.bake"
    bl_label = "Bake Selected"
    bl_options = {'REGISTER', 'UNDO'}

    make_single_user: bpy.props.BoolProperty(
        name="Make Single User",
        description="Give objects that share a mesh their own copy, so that each can hold its own transfer",
        default=False)
    apply_modifiers: bpy.props.BoolProperty(
        name="Apply Modifiers",
        description="Apply modifiers that change the topology of baked objects before baking",
        default=False)

    #: Seconds between the modal operator's looks at the worker thread.
    TIMER_INTERVAL = 0.1

    @classmethod
    def poll(cls, context):
        return any(o.type == 'MESH' for o in context.selected_objects)

    def _option(self, context, name):
        """The operator's option when a script (or Adjust Last Operation) gives it, else the panel's setting of
        the same name (scene.shprt), so that the Bake box's Apply Modifiers and Make Single User reach the bake."""
        return getattr(self, name) if self.properties.is_property_set(name) else getattr(context.scene.shprt, name)

    def _job(self, context):
        return panel_bake_job(context, self._option(context, "make_single_user"),
                              self._option(context, "apply_modifiers"))

    def _say(self, kind, text):
        """Report a line in the panel's terms (Operator.report cannot be overridden: RNA's comes first)."""
        self.report(kind, in_panel_terms(text))

    def _leave_edit_mode(self, context):
        """Leave Edit Mode, as Blender's own bake does: the edits reach the meshes, and attributes
        written afterwards are not overwritten by the edit copy. Returns whether it left."""
        self.was_editing = context.mode.startswith('EDIT') and context.active_object is not None
        if self.was_editing:
            bpy.ops.object.mode_set(mode='OBJECT')

    def _return_to_edit_mode(self, context):
        if getattr(self, "was_editing", False) and context.active_object is not None:
            bpy.ops.object.mode_set(mode='EDIT')
            self.was_editing = False

    def _finish(self, job):
        result = job.finish()
        # The bake is written from here on: a failure while reporting it or showing its preview must not
        # say that nothing changed, nor cancel the operator (its undo step holds the new bake).
        try:
            return self._after_commit(job, result)
        except Exception as error:               # the preview is a view of the bake, not the bake
            self._say({'WARNING'}, f"the bake was written, but showing its preview failed: {error}")
            return {'FINISHED'}

    def _after_commit(self, job, result):
        for note in result.notes:
            self._say({'WARNING'}, note)
        for entry in result.objects:
            texels = getattr(entry, "texels", None)
            if texels and not texels.get("covered_texels"):
                # (the bake finished, but its maps hold nothing: say so, naming the object and its UV map)
                width, height = texels["resolution"]
                self._say({'WARNING'}, f"object '{entry.name}': no texel of UV map '{texels['uv_map']}' is "
                                       f"covered at {width} x {height} (its UV faces have no area there): its "
                                       f"maps hold no transfer; unwrap it (UV > Unwrap)")
        for line in getattr(result, "chosen_lines", []):
            self._say({'INFO'}, line)
        self._say({'INFO'}, bake_summary(result))
        if bpy.context.scene.shprt.assign_preview and bpy.context.scene.shprt.bake_target == 'VERTICES':
            shown = self._show_preview([t.name for t in job.targets])
        elif bpy.context.scene.shprt.assign_preview:
            from ..preview.texel_material import assign_texel_preview
            for target in job.targets:
                assign_texel_preview(target.object)
            shown = bool(job.targets)
        else:
            shown = False
        if shown and not refresh_preview_light(bpy.context.scene):
            self._say({'WARNING'}, NO_LIGHT_YET)
        return {'FINISHED'}

    def _show_preview(self, names):
        """Give baked objects with no material the preview material (the setting 'Preview After Bake');
        whether any of them shows the preview."""
        from ..preview.material import assign_preview, shows_preview
        objects = [bpy.data.objects[n] for n in names if n in bpy.data.objects]
        from ..scene.materials import is_texel_preview
        # A texel preview left in a mesh's own slot: the texel bake it showed is replaced by this one.
        bare = [o for o in objects if all(slot.material is None or is_texel_preview(slot.material)
                                          for slot in o.material_slots)]
        for obj in bare:
            assign_preview(obj)
        kept = [o.name for o in objects if o not in bare and not shows_preview(o)]
        if kept:
            self._say({'INFO'}, f"{len(kept)} baked object(s) keep their own material "
                                  f"(Assign Preview Material shows the bake): {', '.join(kept[:5])}"
                                  f"{' ...' if len(kept) > 5 else ''}")
        return any(shows_preview(o) for o in objects)

    def execute(self, context):
        """Bake at once (scripts and background mode)."""
        self._leave_edit_mode(context)
        try:
            return self._execute(context)
        finally:
            self._return_to_edit_mode(context)

    def _execute(self, context):
        from ...core.bake.transfer import BakeCancelled
        from ...farm.dask_driver import ClusterError
        from ..scene.bake_inputs import BakeInputError
        try:
            job = self._job(context)
        except (BakeInputError, ValueError, ClusterError) as error:
            self._say({'ERROR'}, str(error))
            return {'CANCELLED'}
        wm = context.window_manager
        wm.progress_begin(0, 1000)
        try:
            job.run(progress=lambda done, total: wm.progress_update(int(1000 * done / max(total, 1))))
            return self._finish(job)
        except (ValueError, FloatingPointError, ClusterError) as error:
            job.discard()
            self._say({'ERROR'}, str(error))
            return {'CANCELLED'}
        except MemoryError as error:
            job.discard()
            self._say({'ERROR'}, out_of_memory_message(error, context.scene.shprt))
            return {'CANCELLED'}
        except BakeCancelled:
            job.discard()
            self._say({'WARNING'}, "bake cancelled; nothing was changed")
            return {'CANCELLED'}
        finally:
            wm.progress_end()

    def invoke(self, context, event):
        """Bake in a worker thread and stay responsive: progress, time left, ESC to cancel."""
        import threading
        import time
        from ...farm.dask_driver import ClusterError
        from ..scene.bake_inputs import BakeInputError
        self._leave_edit_mode(context)
        try:
            self.job = self._job(context)
        except (BakeInputError, ValueError, ClusterError) as error:
            self._return_to_edit_mode(context)
            self._say({'ERROR'}, str(error))
            return {'CANCELLED'}
        self.done, self.total, self.error = 0, max(self.job.total_points, 1), None
        self.cancel_requested = False
        self.started = time.perf_counter()

        def work():
            try:
                self.job.run(progress=self._progress, should_cancel=lambda: self.cancel_requested)
            except BaseException as error:          # handed to the main thread
                self.error = error

        self.thread = threading.Thread(target=work, name="shprt bake", daemon=True)
        self.thread.start()
        wm = context.window_manager
        wm.progress_begin(0, 1000)
        self.timer = wm.event_timer_add(self.TIMER_INTERVAL, window=context.window)
        wm.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def _progress(self, done, total):
        self.done, self.total = done, max(total, 1)

    def _status(self, context):
        import time
        fraction = self.done / self.total
        elapsed = time.perf_counter() - self.started
        left = f", about {elapsed * (1 - fraction) / fraction:.0f} s left" if fraction > 0.02 else ""
        spec = getattr(self.job, "spec", None)          # a ClusterBake: say where the rays are traced
        where = f" on {spec}" if spec else ""
        text = f"SH PRT bake{where}: {100 * fraction:.0f}%{left} (Esc to cancel)"
        if context.workspace is not None:
            context.workspace.status_text_set(text)
        context.window_manager.progress_update(int(1000 * fraction))

    def _cleanup(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self.timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == 'ESC' and not self.cancel_requested:
            self.cancel_requested = True          # the worker stops at its next block
        if event.type != 'TIMER':
            # Other events are held, not passed on: the scene must not change under the worker.
            return {'RUNNING_MODAL'}
        if self.thread.is_alive():
            self._status(context)
            return {'RUNNING_MODAL'}
        self._cleanup(context)
        try:
            return self._end(self.job)
        finally:
            self._return_to_edit_mode(context)       # after writing: Edit Mode then starts from the baked mesh

    def _end(self, job):
        from ...core.bake.transfer import BakeCancelled
        if self.error is not None:
            job.discard()
            if isinstance(self.error, BakeCancelled):
                self._say({'WARNING'}, "bake cancelled; nothing was changed")
            elif isinstance(self.error, MemoryError):
                self._say({'ERROR'}, out_of_memory_message(self.error, bpy.context.scene.shprt))
            else:
                self._say({'ERROR'}, str(self.error))
            return {'CANCELLED'}
        try:
            return self._finish(job)
        except (ValueError, FloatingPointError) as error:
            job.discard()
            self._say({'ERROR'}, str(error))
            return {'CANCELLED'}
        except MemoryError as error:
            job.discard()
            self._say({'ERROR'}, out_of_memory_message(error, bpy.context.scene.shprt))
            return {'CANCELLED'}


#: Said where a preview material is shown while no light is stored (the preview shades with nothing).
NO_LIGHT_YET = "no light is stored yet: the preview is black until Project World (or Project Lights)"


def refresh_preview_light(scene):
    """Write the scene's stored light into the SHPRT Preview group; False when none is stored."""
    from ..scene.light_store import stored_light
    from ..preview.material import update_preview_light
    light = stored_light(scene)
    if light is None:
        return False
    update_preview_light(light)
    return True


class SHPRT_OT_assign_preview(bpy.types.Operator):
    """Show the bake in the viewport: give the selected baked objects the SHPRT Preview material (an object's own materials stay on its mesh; their base colour is kept)"""

    bl_idname = "shprt.assign_preview"
    bl_label = "Assign Preview Material"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        from .panel import bake_kind
        return any(bake_kind(o) for o in context.selected_objects)

    def execute(self, context):
        from ..preview.material import assign_preview
        from ..preview.texel_material import assign_texel_preview
        from .panel import bake_kind
        selected = [o for o in context.selected_objects if o.type == 'MESH']
        baked = [o for o in selected if bake_kind(o)]
        for obj in baked:
            # A vertex bake shows through SHPRT Preview; a mesh with only a texel bake through its texel preview.
            assign_preview(obj) if bake_kind(obj) == "vertices" else assign_texel_preview(obj)
        if not refresh_preview_light(context.scene):
            self.report({'WARNING'}, NO_LIGHT_YET)
        skipped = len(selected) - len(baked)
        self.report({'INFO'}, f"the preview material shows the bake on {len(baked)} object(s)"
                              + (f"; {skipped} selected mesh(es) are not baked" if skipped else ""))
        return {'FINISHED'}


class SHPRT_OT_clear(bpy.types.Operator):
    """Remove the bake of the selected meshes, vertex or texel: this add-on's attributes, its texel maps
    and the bake's metadata"""

    bl_idname = "shprt.clear"
    bl_label = "Clear"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return any(o.type == 'MESH' for o in context.selected_objects)

    def execute(self, context):
        from ..scene.attributes import clear_vertex_bake
        from ..scene.materials import drop_preview_only_materials, release_preview_slots
        from ..scene.texel_images import clear_texel_bake
        selected = [o for o in context.selected_objects if o.type == 'MESH']
        meshes = {o.data for o in selected}
        removed = sum(clear_vertex_bake(mesh) for mesh in meshes)
        maps = sum(clear_texel_bake(mesh) for mesh in meshes)
        for obj in selected:              # the previews linked over the mesh's own materials go with the bake
            release_preview_slots(obj, texels=True)
            release_preview_slots(obj, texels=False)
        emptied = sum(drop_preview_only_materials(mesh) for mesh in meshes)
        self.report({'INFO'}, f"removed {removed} attribute(s) and {maps} texel map(s) from {len(meshes)} mesh(es)"
                              + (f"; {emptied} mesh(es) that had no material have none again" if emptied else ""))
        return {'FINISHED'}


#: The add-on's own package (``shprt_addon``, or ``bl_ext.<repo>.shprt`` once installed): the
#: glTF exporter calls the hooks of packages in ``preferences.addons`` only.
ADDON_PACKAGE = __package__.rsplit(".blender.", 1)[0]


def export_error_line(error):
    """The last line of a failed operator's message (Blender puts the whole traceback in it)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip() and
             not line.strip().startswith("Location:")]
    return lines[-1] if lines else "unknown error"


class SHPRT_OT_export_gltf(bpy.types.Operator):
    """Export the scene as glTF with the PRT data (Blender's exporter, with Attributes on)"""

    bl_idname = "shprt.export_gltf"
    bl_label = "Export glTF"
    bl_options = {'REGISTER'}

    filepath: bpy.props.StringProperty(
        name="File Path", description="The .glb or .gltf file to write", subtype='FILE_PATH', default="")
    filter_glob: bpy.props.StringProperty(default="*.glb;*.gltf", options={'HIDDEN'})
    export_format: bpy.props.EnumProperty(
        name="Format", description="Binary .glb, or .gltf with a separate .bin",
        items=[('GLB', "glTF Binary (.glb)", "One file: JSON and binary data together"),
               ('GLTF_SEPARATE', "glTF Separate (.gltf + .bin)", "JSON, with the binary data in a .bin beside it")],
        default='GLB')
    use_selection: bpy.props.BoolProperty(
        name="Selected Only", description="Export only the selected objects", default=False)
    apply_modifiers: bpy.props.BoolProperty(
        name="Apply Modifiers", description="Export the meshes with their modifiers applied", default=True)
    export_extras: bpy.props.BoolProperty(
        name="Custom Properties", description="Write custom properties as glTF extras", default=True)

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def invoke(self, context, event):
        """From the UI: the file browser, starting at the .blend's name."""
        if not self.filepath:
            stem = bpy.path.display_name_from_filepath(bpy.data.filepath) or "untitled"
            self.filepath = stem + (".glb" if self.export_format == 'GLB' else ".gltf")
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def execute(self, context):
        import os
        if not self.filepath:
            self.report({'ERROR'}, "shprt.export_gltf: no file path given (filepath=...)")
            return {'CANCELLED'}
        unsaved = unsaved_relative_path_error(self.filepath, "glTF export to")
        if unsaved:
            self.report({'ERROR'}, unsaved)
            return {'CANCELLED'}
        path = os.path.abspath(bpy.path.abspath(self.filepath))
        if os.path.isdir(path):
            self.report({'ERROR'}, f"glTF export to '{path}': it is a folder")
            return {'CANCELLED'}
        extension = ".glb" if self.export_format == 'GLB' else ".gltf"
        if not path.lower().endswith(extension):       # the exporter would add it itself
            path = os.path.splitext(path)[0] + extension if path.lower().endswith((".glb", ".gltf")) else path + extension
        folder = os.path.dirname(path)
        if not os.path.isdir(folder):
            self.report({'ERROR'}, f"glTF export to '{path}': the folder '{folder}' does not exist")
            return {'CANCELLED'}
        from ...cli.errors import CommandError
        from ...cli.outputs import check_gltf_output
        try:
            check_gltf_output("glTF export to", path)     # a .gltf's .bin that would land on a folder
        except CommandError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        if ADDON_PACKAGE not in context.preferences.addons:
            self.report({'WARNING'}, f"shprt is registered but not enabled as the add-on '{ADDON_PACKAGE}': "
                                     f"the glTF exporter calls only enabled add-ons' hooks, so no PRT data is written")
        from ..export.gltf_export import exported_objects, last_export_summary, remove_helpers, take_export_failure
        from ..export.gltf_texel_maps import texel_gltf_refusals
        refusals = texel_gltf_refusals(exported_objects(context.scene, {"gltf_selected": self.use_selection}))
        if refusals:
            self.report({'ERROR'}, f"glTF export to '{path}' refused: {in_panel_terms(refusals[0])}")
            return {'CANCELLED'}
        import shutil
        import tempfile
        # Written into a staging folder beside the target and moved into place only when the whole
        # export worked (a .gltf's .bin goes with it), so that a failure leaves no file, nor a half one.
        staging = tempfile.mkdtemp(prefix=f".{os.path.basename(path)}.", suffix=".partial", dir=folder)
        take_export_failure()           # nothing left over from an earlier export
        try:
            try:
                bpy.ops.export_scene.gltf(filepath=os.path.join(staging, os.path.basename(path)),
                                          export_format=self.export_format,
                                          use_selection=self.use_selection, export_apply=self.apply_modifiers,
                                          export_extras=self.export_extras, export_attributes=True)
            except RuntimeError as error:
                self.report({'ERROR'}, f"glTF export to '{path}' failed: {export_error_line(error)}")
                return {'CANCELLED'}
            finally:
                remove_helpers()            # also when the exporter failed before its post-export hook
            failure = take_export_failure()
            if failure:
                # Blender's exporter logged the hook's exception and wrote a file without shprt's data.
                self.report({'ERROR'}, f"glTF export to '{path}' failed: {failure}")
                return {'CANCELLED'}
            moves = [(os.path.join(staging, name), os.path.join(folder, name)) for name in sorted(os.listdir(staging))]
            blocked = [target for _, target in moves if os.path.isdir(target)]
            if blocked:        # (a companion file the exporter wrote, e.g. an image of a .gltf, onto a folder)
                self.report({'ERROR'}, f"glTF export to '{path}': '{blocked[0]}', written beside it, is a folder")
                return {'CANCELLED'}
            try:
                for staged, target in moves:
                    os.replace(staged, target)
            except OSError as error:
                self.report({'ERROR'}, f"glTF export to '{path}' failed: cannot write '{error.filename}': "
                                       f"{error.strerror}")
                return {'CANCELLED'}
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        for line in last_export_summary():
            self.report({'INFO'}, line)
        if self.use_selection and not context.selected_objects:
            self.report({'WARNING'}, f"glTF export to '{path}': Selected Only is on and nothing is selected, "
                                     f"so the file holds no object")
        self.report({'INFO'}, f"exported {path}")
        return {'FINISHED'}


#: Presets from fast preview to final quality: (bands, rays, method, diffuse bounces, traversal, fit,
#: denoise). Production and Final gather bounces: shadowed direct light alone is 10-40% darker than
#: Cycles on grey scenes (issue 14); the third bounce adds 1-5% (docs/NOTES-bounces.md). Preview and
#: Draft trace with Embree's fast test (about 1.3x; a few random rays in ten million pass a
#: shared edge, raytrace/traversal.py); what ships (Production, Final, Mobile) is watertight.
#: Preview denoises: at 32 rays the filter reaches the error of about 1.3x the rays on vertices and
#: 1.2x on texels; from 128 rays it gains little on vertices and loses on texels
#: (docs/NOTES-bake.md, docs/NOTES-texels.md), so the others do not.
PRESETS = {
    'PREVIEW': (3, 32, 'FLOAT', 0, 'FAST', 'POINT', True),
    'DRAFT': (3, 128, 'FLOAT', 0, 'FAST', 'POINT', False),
    'PRODUCTION': (3, 256, 'M3', 2, 'WATERTIGHT', 'POINT', False),
    'FINAL': (3, 1024, 'M1', 3, 'WATERTIGHT', 'POINT', False),
    'MOBILE': (3, 256, 'M4', 0, 'WATERTIGHT', 'POINT', False),
}


class SHPRT_OT_apply_preset(bpy.types.Operator):
    """Set bands, rays, method, diffuse bounces, traversal, fit and denoise for a quality level"""

    bl_idname = "shprt.apply_preset"
    bl_label = "Apply Preset"
    bl_options = {'REGISTER', 'UNDO'}

    preset: bpy.props.EnumProperty(
        name="Preset", description="Quality level",
        items=[('PREVIEW', "Preview", "32 rays, float, fast traversal, denoised: seconds, soft"),
               ('DRAFT', "Draft", "128 rays, float, fast traversal"),
               ('PRODUCTION', "Production", "256 rays, M3 (6 bytes per vertex), 2 diffuse bounces, watertight"),
               ('FINAL', "Final", "1024 rays, M1 (9 bytes per vertex), 3 diffuse bounces, watertight"),
               ('MOBILE', "Mobile", "256 rays, M4 (4 bytes per vertex), watertight")],
        default='PRODUCTION')

    def execute(self, context):
        s = context.scene.shprt
        s.bands, s.rays, s.method, s.bounces, s.traversal, s.fit, s.denoise = PRESETS[self.preset]
        return {'FINISHED'}


classes = (SHPRT_OT_project_world, SHPRT_OT_bake, SHPRT_OT_assign_preview, SHPRT_OT_clear, SHPRT_OT_export_gltf, SHPRT_OT_apply_preset)
