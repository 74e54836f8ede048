"""System tools the tests install from Debian's packages when they are missing.

glslangValidator (Debian's glslang-tools) compiles the generated shaders; Chromium
(Debian's chromium) runs the viewer. When one is missing and we are root, apt-get
installs it; SHPRT_NO_APT=1 forbids that. Where it cannot be had, the test skips and
says why (the apt-get output's tail included), so a skip never hides a failure.
"""

import os
import shutil
import subprocess

import pytest


def apt_get_install(package, found, timeout):
    """Run apt-get install ``package`` (then apt-get update and again: the lists may be
    absent or stale) until ``found()`` is true. Returns '' on success, else the log."""
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    install = ["apt-get", "install", "-y", "-q", package]
    log = []
    for commands in ([install], [["apt-get", "update", "-q"], install]):
        try:
            for command in commands:
                result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)
                log.append(f"{' '.join(command)}: exit {result.returncode}: {result.stderr.strip()[-300:]}")
                if result.returncode:
                    break
        except (OSError, subprocess.TimeoutExpired) as error:
            log.append(f"{' '.join(command)}: {error}")
        if found():
            return ""
    return " | ".join(log)


def ensure_system_tool(what, locate, package, timeout):
    """The path ``locate()`` gives for ``what`` (a tool's name), installing Debian's
    ``package`` by apt-get first when it returns None; pytest.skip, saying why, when the
    tool cannot be had."""
    path = locate()
    if path:
        return path
    if os.environ.get("SHPRT_NO_APT"):
        pytest.skip(f"{what} is missing and SHPRT_NO_APT forbids apt-get install {package}")
    if not hasattr(os, "geteuid") or os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip(f"{what} is missing, and installing {package} needs apt-get as root")
    log = apt_get_install(package, lambda: locate() is not None, timeout)
    path = locate()
    if not path:
        pytest.skip(f"{what} is missing and apt-get install {package} failed: {log}")
    return path
