"""Every file a command writes: checked before any work, written whole, all of them or none.

A command plans each output (flag and path) before it opens a scene or traces a ray;
planning refuses a folder given as a file, a parent that is a file, two flags naming
one file, a flag naming one of the run's own inputs (the .blend, the --hdri image, a
job or part file: :class:`Outputs` is told them first), a missing folder it cannot
make (it makes one it can, and removes it again if the run fails), and a folder it
cannot write in, by making the output's staging
folder there (``.NAME.XXXX.partial``, beside the target so that the final rename stays
on one file system). Writers write into :meth:`Outputs.staging_path`, under the
target's own name, so that an exporter that writes companion files (a .gltf's .bin)
names them as it would beside the target. Only :meth:`Outputs.commit`, after every
output is written, renames them into place; a failure anywhere before it, or an
exception out of the ``with`` block, removes every staging folder, and a rename that
fails during the commit removes the outputs already renamed, so a run leaves all of
its outputs or none (an older file a committed output had replaced is not restored).
"""

import os
import shutil
import tempfile

from .errors import CommandError


#: Flags whose file is staged beside the target rather than in a staging folder: Blender
#: rewrites a saved .blend's relative paths (images, libraries) relative to the folder it
#: is saved in, so a .blend saved one folder deeper would point one folder too far up.
STAGED_BESIDE = {"--save"}


def check_gltf_output(flag, path):
    """CommandError unless ``path`` is a glTF file name: .glb, or .gltf whose .bin (written beside it)
    is not a folder; checked before any work, as the other outputs are."""
    stem, extension = os.path.splitext(path)
    if extension.lower() not in (".glb", ".gltf"):
        raise CommandError(f"{flag} '{path}' must end in .glb (binary) or .gltf (with a .bin beside it)")
    buffer = stem + ".bin"
    if extension.lower() == ".gltf" and os.path.isdir(buffer):
        raise CommandError(f"{flag} '{path}': its buffer '{buffer}', written beside it, is a folder")


class PlannedOutput:
    """One output: the flag that named it, its absolute target path, its staging folder
    (or, for a flag of STAGED_BESIDE, its staging file in the target's own folder), and
    the names of the inputs it may replace."""

    def __init__(self, flag, path, staging, beside=False, may_replace=()):
        self.flag, self.path, self.staging, self.beside = flag, path, staging, beside
        self.may_replace = tuple(may_replace)

    @property
    def staging_path(self):
        return self.staging if self.beside else os.path.join(self.staging, os.path.basename(self.path))


def check_output_path(flag, path):
    """The absolute target of ``flag PATH``, or CommandError naming the flag and the path.

    A missing folder is fine here (:meth:`Outputs.plan` makes it) unless the nearest
    existing part of the path is a file."""
    if not path:
        raise CommandError(f"{flag} needs a file name")
    target = os.path.abspath(path)
    if os.path.isdir(target):
        raise CommandError(f"{flag} '{path}' is a folder; give a file name")
    existing = os.path.dirname(target)
    while not os.path.exists(existing) and os.path.dirname(existing) != existing:
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise CommandError(f"{flag} '{path}': '{existing}' is not a folder")
    return target


def same_file(a, b):
    """Whether paths ``a`` and ``b`` name one file: the same file on disk when both exist (a hard
    link, a symlink, another spelling of the path), else the same real path."""
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def check_not_an_input(flag, path, target, inputs, may_replace=()):
    """CommandError naming the flag and the file when ``target`` (``flag PATH``'s absolute path) is
    one of ``inputs`` ((name, path) pairs) other than those named in ``may_replace``."""
    for name, source in inputs:
        if source and name not in may_replace and same_file(source, target):
            raise CommandError(f"{flag} '{path}' names this command's input {name} '{source}': writing it "
                               f"would replace it; give another file")


def _make_folder(flag, path, folder):
    """Make ``folder`` and its missing parents; returns the top-most folder made (None: it existed)."""
    if os.path.isdir(folder):
        return None
    top = folder
    while not os.path.exists(os.path.dirname(top)):
        top = os.path.dirname(top)
    try:
        os.makedirs(folder)
    except OSError as error:
        raise CommandError(f"{flag} '{path}': cannot make folder '{folder}': {error.strerror or error}") from None
    return top


class Outputs:
    """The outputs of one run; use as ``with Outputs(inputs) as outputs: ... outputs.commit()``.

    inputs : (name, path) pairs of the files the run reads (``("FILE.blend", args.blend)``,
    ``("--hdri", args.hdri)``; a None path is skipped): no output may replace one, unless
    :meth:`plan` is told it may (an in-place ``--save`` of the input .blend)."""

    def __init__(self, inputs=()):
        self.inputs = [(name, path) for name, path in inputs if path]
        self.planned = []
        self.written = []
        #: Folders that planning made: removed again unless the run commits.
        self.made_folders = []

    def plan(self, flag, path, may_replace=()):
        """Check ``flag PATH`` and make its staging folder; returns the PlannedOutput.

        may_replace : names of inputs this output may replace (bake's ``--save`` may name
        ``FILE.blend``: an in-place save)."""
        target = check_output_path(flag, path)
        for other in self.planned:
            if same_file(other.path, target):
                raise CommandError(f"{flag} and {other.flag} name the same file '{path}'")
        self._check_not_an_input(flag, path, target, may_replace)
        made = _make_folder(flag, path, os.path.dirname(target))
        if made is not None:
            self.made_folders.append(made)
        beside = flag in STAGED_BESIDE
        try:
            if beside:
                handle, staging = tempfile.mkstemp(prefix=f".{os.path.basename(target)}.",
                                                   suffix=".partial" + os.path.splitext(target)[1],
                                                   dir=os.path.dirname(target))
                os.close(handle)
                os.remove(staging)            # the writer makes it; an empty one would count as written
            else:
                staging = tempfile.mkdtemp(prefix=f".{os.path.basename(target)}.", suffix=".partial",
                                           dir=os.path.dirname(target))
        except OSError as error:
            raise CommandError(f"{flag} '{path}': cannot write in folder '{os.path.dirname(target)}': "
                               f"{error.strerror or error}") from None
        output = PlannedOutput(flag, target, staging, beside, may_replace)
        self.planned.append(output)
        return output

    def _check_not_an_input(self, flag, path, target, may_replace=()):
        check_not_an_input(flag, path, target, self.inputs, may_replace)

    def add_inputs(self, inputs):
        """More files the run reads, known once the scene is open (its libraries, its images'
        files): (name, path) pairs, those that exist kept; the commit checks every output
        against them, before it renames anything."""
        self.inputs += [(name, path) for name, path in inputs if path and os.path.isfile(path)]

    def get(self, flag):
        for output in self.planned:
            if output.flag == flag:
                return output
        raise KeyError(flag)

    def staging_path(self, flag):
        """Where the writer of ``flag`` writes: the staging folder, under the target's name."""
        return self.get(flag).staging_path

    def commit(self):
        """Rename every staged file into place; returns the paths written, in plan order."""
        moved = []
        try:
            for output in self.planned:
                if not os.path.exists(output.staging_path):
                    raise CommandError(f"{output.flag} '{output.path}' was not written")
                # Inputs found after planning (add_inputs), and a companion file (a .gltf's .bin): no
                # file renamed into place may replace one.
                destinations = [output.path] if output.beside else \
                    [os.path.join(os.path.dirname(output.path), name) for name in os.listdir(output.staging)]
                for destination in destinations:
                    self._check_not_an_input(output.flag, destination, destination, output.may_replace)
            for output in self.planned:
                if output.beside:
                    os.replace(output.staging, output.path)
                    moved.append(output.path)
                    continue
                for name in sorted(os.listdir(output.staging)):
                    destination = os.path.join(os.path.dirname(output.path), name)
                    os.replace(os.path.join(output.staging, name), destination)
                    moved.append(destination)
        except OSError as error:
            for path in moved:
                _remove(path)
            raise CommandError(f"writing the outputs failed ({error.strerror or error}: "
                               f"'{error.filename}'); none was kept") from None
        except CommandError:
            for path in moved:
                _remove(path)
            raise
        finally:
            self.discard(keep_folders=bool(moved))
        self.written = moved
        return moved

    def discard(self, keep_folders=False):
        """Remove every staging folder and what is in it, and (unless kept) the folders planning made."""
        for output in self.planned:
            if output.beside:
                _remove(output.staging)
            else:
                shutil.rmtree(output.staging, ignore_errors=True)
        if not keep_folders:
            for folder in reversed(self.made_folders):
                shutil.rmtree(folder, ignore_errors=True)
            self.made_folders = []

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback):
        self.discard(keep_folders=bool(self.written))
        return False


def _remove(path):
    try:
        if os.path.isdir(path):
            shutil.rmtree(path)
        else:
            os.remove(path)
    except OSError:
        pass
