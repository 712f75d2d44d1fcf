import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from cmms_drake import generated_cache
from cmms_drake.errors import CmmsError

SOURCE = ("def f(q, p, out):\n    for k in range(out.shape[1]):\n        q0 = q[0, k]\n        p0 = p[0, k]\n"
          "        out[0, k] = np.sqrt(q0) * p0\n        out[1, k] = q0 - 2.5\n")

#: A later process compiles SOURCE, calls it once and prints its values and numba's cache counts.
SCRIPT = f"""
import numpy as np
from cmms_drake import generated_cache
f = generated_cache.compiled({SOURCE!r}, "f")
out = np.empty((2, 3))
f(np.array([[1.0, 4.0, 9.0]]), np.array([[0.5, 0.5, 2.0]]), out)
print(repr(out.tolist()), sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))
"""


def _run(directory):
    environment = {**os.environ, "CMMS_DRAKE_CACHE_DIR": str(directory)}
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=environment, capture_output=True, text=True,
                          check=True)
    values, hits, misses = done.stdout.rsplit(" ", 2)
    return values, int(hits), int(misses)


def _values(function):
    out = np.empty((2, 3))
    function(np.array([[1.0, 4.0, 9.0]]), np.array([[0.5, 0.5, 2.0]]), out)
    return out


def test_a_later_process_loads_the_compiled_function(tmp_path):
    """The first process compiles the function and numba keeps its code beside the module file;
    the next loads it from there (a cache hit, no compile), with the same values."""
    first, hits, misses = _run(tmp_path)
    assert (hits, misses) == (0, 1)
    second, hits, misses = _run(tmp_path)
    assert (hits, misses) == (1, 0)
    assert first == second == repr([[0.5, 1.0, 6.0], [-1.5, 1.5, 6.5]])
    files = list(tmp_path.glob("f_*.py"))
    assert len(files) == 1 and SOURCE in files[0].read_text()
    assert list((tmp_path / "__pycache__").glob(f"{files[0].stem}*.nbi"))


def test_a_module_file_is_written_once(tmp_path, monkeypatch):
    """Compiling the same source again leaves its file as it was (numba's cache checks the file's
    time stamp); another source gets a file of its own."""
    monkeypatch.setenv("CMMS_DRAKE_CACHE_DIR", str(tmp_path))
    np.testing.assert_array_equal(_values(generated_cache.compiled(SOURCE, "f")), [[0.5, 1.0, 6.0], [-1.5, 1.5, 6.5]])
    path, = tmp_path.glob("f_*.py")
    stamp = path.stat().st_mtime_ns
    generated_cache.compiled(SOURCE, "f")
    assert path.stat().st_mtime_ns == stamp
    generated_cache.compiled(SOURCE.replace("2.5", "3.5"), "f")
    assert len(list(tmp_path.glob("f_*.py"))) == 2


def test_without_a_directory_the_function_is_compiled_in_memory(tmp_path, monkeypatch):
    """An empty CMMS_DRAKE_CACHE_DIR keeps nothing on disk, and a directory that cannot be made
    (under a file) is passed over: the function is compiled in memory, with the same values."""
    blocker = tmp_path / "a file"
    blocker.write_text("")
    for chosen in ("", str(blocker / "cache")):
        monkeypatch.setenv("CMMS_DRAKE_CACHE_DIR", chosen)
        assert generated_cache.directory() == (pathlib.Path(chosen) if chosen else None)
        np.testing.assert_array_equal(_values(generated_cache.compiled(SOURCE, "f")),
                                      [[0.5, 1.0, 6.0], [-1.5, 1.5, 6.5]])
    assert sorted(path.name for path in tmp_path.iterdir()) == ["a file"]


def test_the_default_directory_is_in_the_user_cache(monkeypatch):
    """Without CMMS_DRAKE_CACHE_DIR: cmms_drake in $XDG_CACHE_HOME, else in ~/.cache."""
    monkeypatch.delenv("CMMS_DRAKE_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", "/somewhere")
    assert generated_cache.directory() == pathlib.Path("/somewhere/cmms_drake")
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert generated_cache.directory() == pathlib.Path(os.path.expanduser("~")) / ".cache" / "cmms_drake"


def test_bad_input_gets_the_package_error(tmp_path, monkeypatch):
    """Source that is not text, a name that is not an identifier, and a source that does not
    define its name are refused, with a cache directory and without."""
    for chosen in (str(tmp_path), ""):
        monkeypatch.setenv("CMMS_DRAKE_CACHE_DIR", chosen)
        for source, name in ((b"def f(): pass", "f"), (SOURCE, "f g"), (SOURCE, None), (SOURCE, "../f")):
            with pytest.raises(CmmsError, match="Python source text and the identifier"):
                generated_cache.compiled(source, name)
        with pytest.raises(CmmsError, match="defines no function 'g'"):
            generated_cache.compiled(SOURCE, "g")
