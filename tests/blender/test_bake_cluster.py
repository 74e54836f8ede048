"""``bake --cluster``: Dask's LocalCluster traces the bake bit-identically to the plain bake; a scheduler
that is gone, or a missing 'distributed', is one line and leaves no output.

The reference is the plain ``bake`` of the sample scene at a low ray count; every SHPRT_
attribute must be the same bytes.
"""

import os
import socket
import subprocess
import sys

import pytest

from bake_scenes import REPO, CliResult, run_cli
from job_helpers import RAYS, SAMPLE, baked_attributes

pytestmark = pytest.mark.blender

#: The command line with Dask's package blocked, as on a machine without the optional dependency.
WITHOUT_DISTRIBUTED = r"""
import runpy, sys
sys.modules["distributed"] = None
sys.argv = ["shprt_addon"] + sys.argv[1:]
runpy.run_module("shprt_addon", run_name="__main__", alter_sys=True)
"""


def _needs_distributed():
    pytest.importorskip("distributed", reason="--cluster needs the optional 'distributed' package "
                                              "(requirements-cluster.txt)")


@pytest.mark.slow
def test_local_cluster_equals_the_plain_bake(addon, tmp_path):
    _needs_distributed()
    plain = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 5, "--save", tmp_path / "plain.blend")
    assert plain.returncode == 0, plain
    cluster = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 5, "--cluster", "local:2",
                      "--save", tmp_path / "cluster.blend", "--report", tmp_path / "cluster.json")
    assert cluster.returncode == 0, cluster
    assert "embree)" in cluster.stdout, "the workers traced with Embree"
    assert baked_attributes(tmp_path / "cluster.blend") == baked_attributes(tmp_path / "plain.blend")


@pytest.mark.slow
def test_a_scheduler_that_is_gone_is_one_line_and_writes_nothing(tmp_path):
    _needs_distributed()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "never.blend"
    result = run_cli("bake", SAMPLE, "--rays", RAYS, "--cluster", f"tcp://127.0.0.1:{port}", "--save", out)
    assert result.returncode == 2 and len(result.errors) == 1, result
    assert f"127.0.0.1:{port}" in result.errors[0]
    assert not out.exists()


def test_without_distributed_cluster_is_one_line(tmp_path):
    out = tmp_path / "never.blend"
    completed = subprocess.run([sys.executable, "-c", WITHOUT_DISTRIBUTED, "bake", SAMPLE, "--cluster", "local:2",
                                "--save", str(out)], cwd=REPO, capture_output=True, text=True, timeout=120)
    result = CliResult(completed)
    assert result.returncode == 2 and len(result.errors) == 1, result
    assert "pip install distributed" in result.errors[0]
    assert not out.exists() and not os.listdir(tmp_path)


def test_bad_cluster_address_is_one_line(tmp_path):
    result = run_cli("bake", SAMPLE, "--cluster", "local:0", "--save", tmp_path / "x.blend")
    assert result.returncode == 2 and "local:N" in result.errors[0], result
