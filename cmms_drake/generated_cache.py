"""Compiled generated functions kept between processes.

The functions generated from Drake's symbolic plant compile themselves with numba on their second
call (:class:`~cmms_drake.symbolic_dynamics.GeneratedFunction`; or at once,
:meth:`~cmms_drake.bounds.CmmsProblem.compile_dynamics`), seconds for a spatial arm. This module
writes each one's source to a module file of its own in a cache directory, named by a digest of
its text, and numba keeps the machine code beside it (``cache=True``): a later process with arms
of the same structure loads it in a fraction of a second instead of compiling it again.

The directory is ``$CMMS_DRAKE_CACHE_DIR``, else ``cmms_drake`` in ``$XDG_CACHE_HOME``, else in
``~/.cache``; setting ``CMMS_DRAKE_CACHE_DIR`` to the empty string keeps nothing on disk. Where the
directory cannot be written the function is compiled in memory, as without a cache. A file is
written once (to a temporary name, then renamed, so that processes compiling at once never read a
half-written one) and never changed: its name changes with its text. Delete the directory to
reclaim its space; nothing else needs it.
"""

import hashlib
import importlib.util
import os
import pathlib
import sys
import threading

from cmms_drake.errors import CmmsError, plain

#: What precedes a generated source: the modules it uses and numba's decorator (``cache`` for a
#: module file: numba caches only functions of files).
_HEADER = 'import numpy as np\nfrom numba import njit\n\n\n@njit(cache={cache}, error_model="numpy")\n'


def directory():
    """The cache directory (a ``pathlib.Path``), or None where ``CMMS_DRAKE_CACHE_DIR`` is empty."""
    chosen = os.environ.get("CMMS_DRAKE_CACHE_DIR")
    if chosen is not None:
        return pathlib.Path(chosen) if chosen else None
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(home) / "cmms_drake"


def compiled(source, name):
    """numba's compilation of the function ``name`` that ``source`` (Python, using ``np``) defines:
    from its module file in :func:`directory` (numba compiles it on its first call and later
    processes load that), else compiled in memory. A source that is not text, or a name that
    is not a Python identifier, is refused with the package's error."""
    if not isinstance(source, str) or not isinstance(name, str) or not name.isidentifier():
        raise CmmsError(f"compiled takes Python source text and the identifier of its function, got "
                        f"{type(source).__name__} and {plain(name)}")
    path = _module_file(_HEADER.format(cache=True) + source, name)
    if path is not None:
        module_name = f"cmms_drake_generated_{path.stem}"
        spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module  # (numba imports it by name to load its cache)
        try:
            spec.loader.exec_module(module)
            return _defined(vars(module), name)
        except RuntimeError:  # numba's: nowhere to write its cache beside the file or in its own
            del sys.modules[module_name]
    namespace = {}
    exec(compile(_HEADER.format(cache=False) + source, f"<cmms_drake compiled {name}>", "exec"), namespace)
    return _defined(namespace, name)


def _defined(namespace, name):
    """The function ``name`` of a source's ``namespace``, or the package's error."""
    if name not in namespace:
        raise CmmsError(f"the source given to compiled defines no function {name!r}")
    return namespace[name]


def _module_file(text, name):
    """The module file holding ``text`` in the cache directory, written if it is not there; None
    where there is no directory or it cannot be written."""
    folder = directory()
    if folder is None:
        return None
    path = folder / f"{name}_{hashlib.sha256(text.encode()).hexdigest()[:24]}.py"
    temporary = path.with_name(f"{path.stem}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        if path.is_file() and path.read_text() == text:
            return path
        folder.mkdir(parents=True, exist_ok=True)
        temporary.write_text(text)
        os.replace(temporary, path)
    except (OSError, UnicodeDecodeError):
        _remove(temporary)
        return None
    return path


def _remove(path):
    """Delete ``path`` if it is there (what a failed write left), whatever stops that."""
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass
