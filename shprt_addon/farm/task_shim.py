"""The function every Dask task runs, sent to the workers by value (its code, not its name).

Inside Blender the add-on's package is ``bl_ext.<repo>.shprt``, a name no worker can
import, and a pip-installed worker knows it as ``shprt_addon``. So the task and the
job travel without naming this package: the job as plain arrays and a JSON string
(dask_driver.job_payload), this module's one function by value (dask_driver.by_value:
the scheduler unpickles the task graph too). On the worker it imports ``shprt_addon`` (``pip install .``),
or, for a LocalCluster started by Blender, loads the client's own package folder under
that name.
"""


def trace_on_worker(payload, start, stop):
    """(start, stop, rows (stop - start, bands**2) float64, back end) of the job in ``payload``."""
    import importlib
    import os
    import sys
    try:
        driver = importlib.import_module("shprt_addon.farm.dask_driver")
    except ImportError:
        import importlib.util
        folder = payload["package_dir"]
        spec = importlib.util.spec_from_file_location("shprt_addon", os.path.join(folder, "__init__.py"),
                                                      submodule_search_locations=[folder])
        package = importlib.util.module_from_spec(spec)
        sys.modules["shprt_addon"] = package
        spec.loader.exec_module(package)
        driver = importlib.import_module("shprt_addon.farm.dask_driver")
    return driver.trace_payload(payload, start, stop)
