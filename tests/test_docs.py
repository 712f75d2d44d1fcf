"""The API reference site (docs/) builds with Sphinx's warnings as errors, so a docstring that breaks
its reStructuredText fails here, and every public name has an entry."""

import dataclasses
import functools
import importlib
import inspect
import pathlib
import subprocess
import sys
import zlib

import pytest

import cmms_drake

DOCS = pathlib.Path(__file__).resolve().parent.parent / "docs"
PACKAGE = pathlib.Path(cmms_drake.__file__).resolve().parent
MODULES = sorted(f"cmms_drake.{p.stem}" for p in PACKAGE.glob("*.py") if p.stem not in ("__init__", "__main__"))


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("docs")
    run = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", "-d", str(out / "doctrees"),
         str(DOCS), str(out / "html")],
        capture_output=True, text=True, timeout=600)
    return run, out / "html"


def inventory(html):
    """The names in the site's objects.inv (Sphinx's format 2: four header lines, then zlib)."""
    data = (html / "objects.inv").read_bytes()
    body = data.split(b"\n", 4)[4]
    return {line.split(" ", 1)[0] for line in zlib.decompress(body).decode().splitlines() if line}


def public_names(module):
    """The functions and classes a module defines (its __all__ if it has one), and their methods,
    properties and fields (dataclass and NamedTuple)."""
    names = getattr(module, "__all__", None) or [
        name for name, obj in vars(module).items()
        if not name.startswith("_") and (inspect.isclass(obj) or inspect.isfunction(obj))
        and obj.__module__ == module.__name__]
    for name in names:
        yield f"{module.__name__}.{name}"
        obj = getattr(module, name)
        if inspect.isclass(obj):
            members = [member for member, value in vars(obj).items() if inspect.isfunction(value)
                       or isinstance(value, (property, functools.cached_property, classmethod, staticmethod))]
            members += getattr(obj, "_fields", ()) if issubclass(obj, tuple) else ()
            members += [field.name for field in dataclasses.fields(obj)] if dataclasses.is_dataclass(obj) else []
            yield from (f"{module.__name__}.{name}.{member}" for member in members if not member.startswith("_"))


def test_docs_build_without_warnings(site):
    run, html = site
    status = run.returncode
    assert status == 0, f"sphinx-build -W failed (exit {status}):\n{run.stderr}{run.stdout[-3000:]}"
    assert (html / "index.html").exists() and (html / "namespace.html").exists()
    for notebook in (DOCS.parent / "tutorials").glob("*.ipynb"):
        assert (html / "tutorials" / f"{notebook.stem}.html").exists()


def test_every_public_name_has_an_entry(site):
    _, html = site
    names = inventory(html)
    missing = [module for module in MODULES if module not in names]
    for module in MODULES:
        missing += [name for name in public_names(importlib.import_module(module)) if name not in names]
    for name in cmms_drake.__all__:  # the namespace page links each to its entry
        obj = getattr(cmms_drake, name)
        if inspect.isclass(obj) or callable(obj):
            target = f"{obj.__module__}.{obj.__qualname__}"
            if target not in names:
                missing.append(f"cmms_drake.{name} ({target})")
    assert not missing, f"no entry in the API reference for: {missing}"


def test_readme_image_is_on_the_front_page(site):
    _, html = site
    assert (html / "_images" / "phase_plane.png").exists()
    assert "phase_plane.png" in (html / "index.html").read_text()
