"""The compiled kernels are compiled once per install: a later process loads every kernel a plan
uses from numba's cache and compiles nothing (a kernel the cache cannot keep would compile again
in every process, seconds each, and grow the cache's index)."""

import os
import pathlib
import subprocess
import sys

#: Plans of each method and integrator (the kernels each compiles) on small grids, numba's
#: warnings (such as "cannot cache") as errors.
SCRIPT = """
import cmms_drake
for case, method, options in (("5.2", "lpp", {}), ("5.1", "old", {}), ("5.1", "fixed", {"alpha": 0.3})):
    for integrator in ("reachability", "switching"):
        cmms_drake.plan(cmms_drake.paper_scenario(case), method, integrator, 21, **options)
"""


def _planned(environment):
    run = subprocess.run([sys.executable, "-W", "error::numba.core.errors.NumbaWarning", "-c", SCRIPT],
                         env=environment, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]


def _cache_files(cache):
    """Each file of the cache folder and its size."""
    return {path: path.stat().st_size for path in pathlib.Path(cache).rglob("*") if path.is_file()}


def test_a_second_process_compiles_nothing(tmp_path):
    environment = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    _planned(environment)  # an empty cache: every kernel compiles and is stored
    stored = _cache_files(tmp_path)
    assert sum(path.suffix == ".nbc" for path in stored) >= 20
    _planned(environment)
    assert _cache_files(tmp_path) == stored  # no kernel compiled again: no entry added, no index grown
