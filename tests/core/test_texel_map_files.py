"""Texel map file names (core/texels/map_files.py): inside the folder, valid everywhere, never two alike."""

import os

from shprt_addon.core.texels.map_files import map_file_names, safe_file_stem


def test_names_that_would_leave_the_folder_or_be_refused_stay_inside_and_valid():
    for name in ("../escape_SHPRT_T0", "a/b_SHPRT_T0", "a\\b_SHPRT_T0", 'c<>:"|?*_SHPRT_T0', ".hidden", "end.",
                 "end ", "tab\there", ""):
        stem = safe_file_stem(name)
        assert stem and os.path.basename(stem) == stem and "/" not in stem and "\\" not in stem, (name, stem)
        assert not stem.startswith(".") and not stem.endswith((".", " ")), (name, stem)
        assert not any(c in stem for c in '<>:"|?*\t'), (name, stem)
    assert safe_file_stem("Suzanne_SHPRT_T0") == "Suzanne_SHPRT_T0"       # ordinary names unchanged


def test_names_that_meet_get_a_number_and_case_counts_as_the_same():
    files = map_file_names(["a/b_SHPRT_T0", "a_b_SHPRT_T0", "A_B_SHPRT_T0", "a_b_SHPRT_Q0"],
                           [".exr", ".exr", ".exr", ".png"])
    assert files == ["a_b_SHPRT_T0.exr", "a_b_SHPRT_T0-2.exr", "A_B_SHPRT_T0-3.exr", "a_b_SHPRT_Q0.png"]
    assert len({f.lower() for f in files}) == len(files)


def test_files_other_images_use_are_not_taken():
    """A second bake into the folder: 'a_b' after 'a/b' was baked there does not write over its file."""
    assert map_file_names(["a_b_SHPRT_T0"], [".exr"], taken={"A_B_SHPRT_T0.exr"}) == ["a_b_SHPRT_T0-2.exr"]
