"""Every public function and class of the package face documents its parameters (numpydoc), by the
names of its signature: a renamed or added argument that the docstring does not follow fails here."""

import inspect
import re
import types

import pytest

import auv_symbolic as auv

SECTION = re.compile(r"^(Parameters|Returns|Yields|Raises|Warns|Examples|Notes|See Also|Attributes|References)\n-+$",
                     re.M)


def documented_parameters(doc: str) -> list[str] | None:
    """Names in the ``Parameters`` section (lines at the section's indentation), or None without one."""
    found = [m for m in SECTION.finditer(doc)]
    start = next((m for m in found if m.group(1) == "Parameters"), None)
    if start is None:
        return None
    end = next((m.start() for m in found if m.start() > start.end()), len(doc))
    names = []
    for line in doc[start.end():end].splitlines():
        if line and not line[0].isspace():
            names += [n.strip().lstrip("*") for n in line.split(" : ")[0].split(",")]
    return names


def face_callables():
    for name in sorted(set(auv.__all__)):
        obj = getattr(auv, name)
        if isinstance(obj, types.ModuleType):  # a callable module: its function carries the docstring
            obj = getattr(obj, name, None)
        if inspect.isfunction(obj) or (inspect.isclass(obj) and not issubclass(obj, BaseException)):
            yield name, obj


@pytest.mark.parametrize("name,obj", list(face_callables()), ids=lambda v: v if isinstance(v, str) else "")
def test_documented_parameters_are_the_signature(name, obj):
    doc = inspect.getdoc(obj) or ""
    assert doc, f"{name} has no docstring"
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):
        pytest.skip(f"{name}: no signature")
    wanted = [p.name for p in signature.parameters.values() if p.name != "self"
              and p.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)]
    documented = documented_parameters(doc)
    if documented is None:
        assert not wanted or inspect.isclass(obj), f"{name}{signature} documents no Parameters"
        return
    variadic = [p.name for p in signature.parameters.values()
                if p.kind in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)]
    assert not [p for p in wanted if p not in documented], f"{name}: undocumented parameters"
    assert not [p for p in documented if p not in wanted + variadic], f"{name}: documented but not in {signature}"


def test_the_section_reader_reads_numpydoc():
    doc = "Title.\n\nParameters\n----------\na, b : float\n    Two.\n**options\n    More.\n\nReturns\n-------\nx : int\n"
    assert documented_parameters(doc) == ["a", "b", "options"]
    assert documented_parameters("No sections.") is None
