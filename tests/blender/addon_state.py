"""What an add-on has hooked into Blender, found by looking rather than by a list of its names.

Used by the register/unregister and install tests, inside their own subprocess
(bpy imports once per process). Hooks are found by the ``__module__`` of what is
registered, so handlers, timers, menu draw functions and classes that someone adds
later are covered without this file knowing them. Not found: draw handlers
(SpaceView3D.draw_handler_add) and msgbus subscriptions, which bpy does not list.
"""

import contextlib
import ctypes
import inspect
import os
import sys
import tempfile

import bpy


def _owned_by(package):
    prefix = package + "."

    def owns(thing):
        thing = getattr(thing, "func", thing)         # functools.partial
        thing = getattr(thing, "__func__", thing)     # bound methods, staticmethod, classmethod
        module = getattr(thing, "__module__", None) or ""
        return module == package or module.startswith(prefix)
    return owns


def _functions_of(package):
    """Every function defined in the package's imported modules, module level and in classes."""
    owns = _owned_by(package)
    for name, module in list(sys.modules.items()):
        if module is None or not (name == package or name.startswith(package + ".")):
            continue
        for value in list(vars(module).values()):
            if inspect.isfunction(value) and owns(value):
                yield value
            elif inspect.isclass(value) and owns(value):
                for member in vars(value).values():
                    member = getattr(member, "__func__", member)
                    if inspect.isfunction(member):
                        yield member


@contextlib.contextmanager
def _c_output():
    """Capture what C code writes to stdout and stderr (Blender's warnings) into a list of one string."""
    libc = ctypes.CDLL(None)
    captured = []
    sys.stdout.flush(), sys.stderr.flush(), libc.fflush(None)
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1), os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            sys.stdout.flush(), sys.stderr.flush(), libc.fflush(None)
            os.dup2(saved[0], 1), os.dup2(saved[1], 2)
            os.close(saved[0]), os.close(saved[1])
            sink.seek(0)
            captured.append(sink.read().decode(errors="replace"))


def cli_command_registered(command):
    """Whether ``blender -c COMMAND`` is taken: bpy lists no commands, but registering a
    duplicate prints a warning, so register a probe, read the warning, remove the probe."""
    with _c_output() as output:
        probe = bpy.utils.register_cli_command(command, lambda argv: 0)
        bpy.utils.unregister_cli_command(probe)
    return f'duplicate command "{command}"' in output[0]


def hooks(package, cli_command=None, property_prefix="shprt"):
    """Descriptions of everything of ``package`` registered in Blender now (empty = nothing)."""
    owns = _owned_by(package)
    found = []
    for name in dir(bpy.types):
        cls = getattr(bpy.types, name, None)
        if name.startswith("SHPRT_") or (inspect.isclass(cls) and owns(cls)):
            found.append(f"class bpy.types.{name}")
        rna = getattr(cls, "bl_rna", None)
        if rna is not None and inspect.isclass(cls):
            found += [f"property bpy.types.{name}.{prop.identifier}" for prop in rna.properties
                      if prop.is_runtime and prop.identifier.startswith(property_prefix)]
        draw_funcs = getattr(getattr(cls, "draw", None), "_draw_funcs", None) or ()
        found += [f"draw function {fn.__name__} on bpy.types.{name}" for fn in draw_funcs if owns(fn)]
    for name in dir(bpy.app.handlers):
        handlers = getattr(bpy.app.handlers, name)
        if isinstance(handlers, list):
            found += [f"handler {getattr(fn, '__name__', fn)} in bpy.app.handlers.{name}"
                      for fn in handlers if owns(fn)]
    found += [f"timer {fn.__module__}.{fn.__qualname__}" for fn in _functions_of(package)
              if bpy.app.timers.is_registered(fn)]
    keyconfig = bpy.context.window_manager.keyconfigs.addon if bpy.context.window_manager else None
    if keyconfig is not None:
        found += [f"keymap item {item.idname} in {keymap.name}" for keymap in keyconfig.keymaps
                  for item in keymap.keymap_items if item.idname.startswith(property_prefix + ".")]
    if package in bpy.context.preferences.addons:
        found.append(f"preferences.addons[{package!r}]")
    if cli_command and cli_command_registered(cli_command):
        found.append(f"cli command {cli_command!r}")
    return found
