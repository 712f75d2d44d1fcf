# Build the site: sphinx-build -b html docs docs/_build/html  (tests/test_docs.py builds it with -W).
"""Sphinx configuration of the cmms_drake API reference.

The front page is the README, the tutorials are the notebooks of ``tutorials/`` with their stored
outputs (``docs/tutorials`` is a symlink to them; nothing is executed) and the API pages are one
``automodule`` page per module of ``cmms_drake/*.py``, generated into ``docs/api/`` (ignored by git)
at every build, and a page of the top-level namespace (``cmms_drake.__all__``).
"""

import functools
import importlib
import importlib.metadata
import inspect
import pathlib
import re

from sphinx.pycode import ModuleAnalyzer

import cmms_drake  # the installed package (pip install -e '.[docs]'): a broken import fails at once

DOCS = pathlib.Path(__file__).resolve().parent
PACKAGE = pathlib.Path(cmms_drake.__file__).resolve().parent

project = "cmms_drake"
author = "the cmms_drake developers"
copyright = "the cmms_drake developers"
release = version = importlib.metadata.version("cmms_drake")

extensions = [
    "myst_nb",  # Markdown pages (myst-parser) and the notebooks
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
]

exclude_patterns = ["_build", "**/.ipynb_checkpoints", "Thumbs.db", ".DS_Store"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# The notebooks are shown with the outputs stored in them; tests/test_tutorials.py runs them.
nb_execution_mode = "off"

# The README is written for GitHub: plain CommonMark with tables, no MyST extensions needed.
myst_enable_extensions = []

# The docstrings are Google style (Args:, Returns:, Raises:, Attributes:).
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
# CmmsPlanner's docstring lists its ports like arguments: "name (size): description".
napoleon_custom_sections = [("Output ports", "params_style"), ("Input ports", "params_style")]

autodoc_default_options = {
    "members": True,
    "undoc-members": True,
    "show-inheritance": True,
    "member-order": "bysource",
}
# Signatures without annotations: units and shapes are in the docstrings, and pydrake's types
# (pybind11 classes) render as long unresolvable paths in signatures.
autodoc_typehints = "none"
autodoc_class_signature = "mixed"

html_theme = "alabaster"
html_title = "cmms_drake"
html_static_path = []

# --- the API pages -----------------------------------------------------------------------------
# One page per module of cmms_drake/*.py, found on disk, so a new module gets its page by itself.
# To leave a module out, add its name here.
API_SKIP = {"__init__", "__main__"}
API_DIR = DOCS / "api"  # generated: ignored by git


def api_modules():
    """The documented modules: ``cmms_drake.<name>`` for every ``cmms_drake/<name>.py``."""
    return sorted(f"cmms_drake.{p.stem}" for p in PACKAGE.glob("*.py") if p.stem not in API_SKIP)


def module_page(name):
    title = f"``{name}``"
    return (f"{title}\n{'=' * len(title)}\n\n"
            f".. automodule:: {name}\n")


def write_api_pages(app):
    """Write docs/api/<module>.rst for each module (only when changed) and remove stale ones."""
    API_DIR.mkdir(exist_ok=True)
    wanted = {f"{name}.rst": module_page(name) for name in api_modules()}
    for path in API_DIR.glob("*.rst"):
        if path.name not in wanted:
            path.unlink()
    for filename, text in wanted.items():
        path = API_DIR / filename
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


def defining_module(name, obj):
    """The module whose page documents ``cmms_drake.<name>``."""
    if isinstance(obj, type) or callable(obj):
        return obj.__module__, obj.__qualname__
    # A constant: the module that assigns it (the others import it).
    assignment = re.compile(rf"^{re.escape(name)}\s*[:=]", re.MULTILINE)
    for module in api_modules():
        if assignment.search((PACKAGE / f"{module.split('.')[-1]}.py").read_text()):
            return module, name
    raise LookupError(f"cmms_drake.{name} is assigned in no module of cmms_drake/")


def summary(obj, module, name):
    """The first paragraph of the docstring (or "#:" comment) of ``module.name`` on one line: the
    whole summary, where autosummary's first sentence would end at "eq." or "Sec."."""
    if inspect.ismodule(obj) or isinstance(obj, type) or callable(obj):
        doc = inspect.cleandoc(obj.__doc__ or "")  # its own, not a base class's
    else:
        doc = "\n".join(ModuleAnalyzer.for_module(module).find_attr_docs().get(("", name), []))
    return " ".join(escape_bars(line.strip()) for line in doc.strip().split("\n\n")[0].splitlines())


def namespace_table():
    """A table of ``cmms_drake.__all__``: each name linked to its entry on its module's page, with
    the summary of that entry (its references resolved in that module, as there)."""
    lines = [".. list-table::", "   :widths: 30 70", ""]
    for name in sorted(cmms_drake.__all__, key=str.lower):
        obj = getattr(cmms_drake, name)
        if inspect.ismodule(obj):  # a submodule exported as a name (cmms_drake.plots)
            lines += [f"   * - :py:mod:`{name} <{obj.__name__}>`", f"     - {summary(obj, obj.__name__, None)}"]
            continue
        module, qualname = defining_module(name, obj)
        lines += [f"   * - :py:obj:`{name} <{module}.{qualname}>`",
                  f"     - .. py:currentmodule:: {module}",
                  "",
                  f"       {summary(obj, module, qualname)}"]
    return "\n".join(lines + ["", ".. py:currentmodule:: cmms_drake"]) + "\n"


def fill_namespace(app, docname, source):
    if docname == "namespace":
        source[0] = source[0].replace("CMMS_DRAKE_ALL_TABLE", namespace_table())


# --- the docstrings ------------------------------------------------------------------------------
# The package writes absolute values and norms as in its papers and the README: |tau| / limit,
# |e| <= 1e-12. In reStructuredText |tau| is a substitution reference (an error where undefined),
# and the docstrings use no substitutions, tables or line blocks: so every bar outside inline
# literals and roles is escaped before napoleon and docutils read it.
_LITERAL = re.compile(r"(``.+?``|:[\w:+-]+:`[^`]*`|`[^`]*`_{0,2})")


def escape_bars(line):
    if line.lstrip().startswith((">>>", "...")):
        return line
    parts = _LITERAL.split(line)
    return "".join(part if i % 2 else part.replace("|", r"\|") for i, part in enumerate(parts))


def plain_bars(app, what, name, obj, options, lines):
    literal_indent = None  # inside a literal block (after "::"): its indentation
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None:
            if line.strip() and indent <= literal_indent:
                literal_indent = None
            else:
                continue
        lines[i] = escape_bars(line)
        if line.rstrip().endswith("::") or line.lstrip().startswith(".. code"):
            literal_indent = indent


# napoleon reads the first line of a constant's, attribute's or property's docstring as
# "type: description" (Google style), but the package writes these docstrings as prose
# ("Rows of an internal-force bound (eq. 8): forces and moments ..."), which would render
# "Rows of an internal-force bound (eq. 8)" as the type. After napoleon: the line joined again.
def prose_attribute_docstrings(app, what, name, obj, options, lines):
    if what not in ("data", "attribute", "property"):
        return
    types = [i for i, line in enumerate(lines) if line.startswith(":type: ")]
    first = next((i for i, line in enumerate(lines) if line.strip()), None)
    if len(types) == 1 and first is not None and first < types[0]:
        kind = lines.pop(types[0])[len(":type: "):]
        lines[first] = f"{kind}: {lines[first]}"


# Every public name gets an entry (undoc-members), the fields of dataclasses and NamedTuples too.
# Their descriptions (units, shapes) are in the class docstring's Attributes: section, which
# napoleon would turn into entries of their own: duplicates of autodoc's entries of the fields.
# So an Attributes: entry of fields moves to the fields' own entries (replacing NamedTuple's
# "Alias for field number N"), and the section keeps only what autodoc cannot see (attributes set
# in __init__). "a, b: description" gives a and b each the description.
_FIELD_ENTRY = re.compile(r"(?P<names>\w+(?:\s*,\s*\w+)*)\s*(?:\((?P<type>[^()]*)\))?\s*:(?:\s+(?P<desc>.*))?$")
_TUPLE_FIELD_DOC = re.compile(r"Alias for field number \d+")


def _indent(line):
    return len(line) - len(line.lstrip())


def attributes_section(lines):
    """The Attributes: section of docstring ``lines`` as (first, end, entries), each entry
    (first, end, names, description lines); None if there is none or it is not all fields."""
    for first, header in enumerate(lines):
        if header.strip() != "Attributes:":
            continue
        entries, entry_indent, end = [], None, first + 1
        for i in range(first + 1, len(lines)):
            line = lines[i]
            if not line.strip():
                if entries:
                    entries[-1][3].append("")
                continue
            if _indent(line) <= _indent(header):
                break
            entry_indent = _indent(line) if entry_indent is None else entry_indent
            if _indent(line) == entry_indent:
                match = _FIELD_ENTRY.match(line.strip())
                if not match:
                    return None
                desc = match["desc"] or ""
                if match["type"]:
                    desc = f"({match['type']}) {desc}"
                entries.append([i, i + 1, re.split(r"\s*,\s*", match["names"]), [desc]])
            elif entries:
                entries[-1][3].append(line[entry_indent + 4:] if _indent(line) >= entry_indent + 4
                                      else line.strip())
            else:
                return None
            entries[-1][1] = end = i + 1
        for entry in entries:
            while entry[3] and not entry[3][-1].strip():
                entry[3].pop()
        return first, end, entries
    return None


def class_fields(cls):
    """The members of a class that autodoc documents without a docstring of their own: its own
    fields and class attributes (and properties without a docstring), not its methods."""
    own = set(vars(cls)) | set(vars(cls).get("__annotations__", {}))
    fields = set()
    for name in own:
        member = vars(cls).get(name)
        if name.startswith("_") or inspect.isroutine(member) or inspect.isclass(member):
            continue
        if isinstance(member, (property, functools.cached_property)) and member.__doc__:
            continue
        fields.add(name)
    return fields


def find_field_docs(app):
    """Give each field named in an Attributes: section the description there, as if it had a "#:"
    comment (autodoc reads those from the module analyzer: for a field without a docstring of its
    own, no autodoc-process-docstring event would come)."""
    for module in api_modules():
        try:
            members = vars(importlib.import_module(module)).values()
            attr_docs = ModuleAnalyzer.for_module(module).find_attr_docs()
        except Exception:  # autodoc reports an unimportable module (a warning, so the build fails)
            continue
        for cls in members:
            if not (inspect.isclass(cls) and cls.__module__ == module and cls.__doc__):
                continue
            section = attributes_section(inspect.cleandoc(cls.__doc__).splitlines())
            fields = class_fields(cls)
            for _, _, names, desc in section[2] if section else ():
                for name in set(names) & fields:
                    attr_docs.setdefault((cls.__qualname__, name), [*desc, ""])


def move_field_docs(app, what, name, obj, options, lines):
    if what in ("class", "exception") and inspect.isclass(obj):
        section = attributes_section(lines)
        if section:
            first, end, entries = section
            fields = class_fields(obj)
            moved = [entry for entry in entries if set(entry[2]) <= fields]
            if len(moved) == len(entries):
                del lines[first:end]
            else:
                for entry in reversed(moved):
                    del lines[entry[0]:entry[1]]
    elif what == "attribute" and _TUPLE_FIELD_DOC.fullmatch("".join(lines).strip()):
        lines[:] = []


def setup(app):
    app.connect("builder-inited", write_api_pages)
    app.connect("builder-inited", find_field_docs)
    app.connect("source-read", fill_namespace)
    # before napoleon (priority 500), which would read "|x|: ..." as a field
    app.connect("autodoc-process-docstring", plain_bars, priority=400)
    app.connect("autodoc-process-docstring", move_field_docs, priority=390)  # before plain_bars
    app.connect("autodoc-process-docstring", prose_attribute_docstrings, priority=600)  # after
