"""The public API documents itself: ``help()`` explains every name, parameter and field.

Cheap: reads docstrings and signatures, and runs the short Examples they carry.
"""

from __future__ import annotations

import dataclasses
import doctest
import inspect
import re

import pytest

import supercav_ctrl as sc

#: Callables that need not document their constructor's parameters, with the reason.
EXEMPT = {
    # Built by sc.closed_loop(), never by hand; its constructor is python-control's
    # InterconnectedSystem.__init__, documented by python-control.
    "ClosedLoop",
    # Built by sc.simulate(); its constructor is python-control's TimeResponseData.__init__.
    "LoopResponse",
}

#: Public dataclasses that are settings (built by users): every number names its unit.
#: Every class named ``...Settings`` is one too.
SETTINGS = ("VehicleParams", "ActuatorLimits", "ReferenceSpec", "Scenario")

_SECTION = re.compile(r"^([A-Z][A-Za-z ]+)\n-{3,}[ \t]*$", re.M)


def _public():
    """``(name, object)`` of every public function and class: ``sc.__all__`` and the
    scenario factories of ``sc.scenarios``."""
    out = {}
    for name in sc.__all__:
        obj = getattr(sc, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            out[name] = obj
    for name in sc.scenarios.__all__:
        obj = getattr(sc.scenarios, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            out.setdefault(f"scenarios.{name}", obj)
    return sorted(out.items())


PUBLIC = _public()
CLASSES = [(n, o) for n, o in PUBLIC if inspect.isclass(o)]
FIELDED = [(n, o) for n, o in CLASSES if dataclasses.is_dataclass(o) or hasattr(o, "_fields")]


def _sections(doc: str) -> dict[str, str]:
    found = list(_SECTION.finditer(doc))
    return {m.group(1).strip(): doc[m.end():found[i + 1].start() if i + 1 < len(found)
                                    else len(doc)]
            for i, m in enumerate(found)}


def _entries(body: str) -> dict[str, str]:
    """``{name: description}`` of a numpydoc section (``a, b : type`` documents both)."""
    out, current = {}, []
    for line in body.splitlines():
        if line and not line[0].isspace():
            current = [n.strip().lstrip("*") for n in line.split(" : ")[0].split(",")]
            for n in current:
                out[n] = ""
        elif line.strip():
            for n in current:
                out[n] = (out[n] + " " + line.strip()).strip()
    return out


def _documented(obj) -> dict[str, str]:
    secs = _sections(inspect.getdoc(obj) or "")
    return {**_entries(secs.get("Attributes", "")), **_entries(secs.get("Parameters", ""))}


def _fields(cls) -> list[str]:
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls)]
    return list(cls._fields)


@pytest.mark.parametrize("name, obj", PUBLIC, ids=[n for n, _ in PUBLIC])
def test_has_a_summary_line(name, obj):
    doc = inspect.getdoc(obj)
    assert doc and doc.strip(), f"{name} has no docstring"
    lines = doc.splitlines()
    assert lines[0].strip(), f"{name}: the docstring starts with a blank line"
    assert len(lines) == 1 or not lines[1].strip(), (
        f"{name}: the summary is more than one line (numpydoc: one line, then a blank one)")


@pytest.mark.parametrize("name, obj", PUBLIC, ids=[n for n, _ in PUBLIC])
def test_every_parameter_is_documented(name, obj):
    if name in EXEMPT:
        return
    params = [p for p in inspect.signature(obj).parameters.values() if p.name != "self"]
    if not params:
        return
    secs = _sections(inspect.getdoc(obj))
    assert "Parameters" in secs or (inspect.isclass(obj) and "Attributes" in secs), (
        f"{name} takes parameters but has no numpydoc Parameters section")
    documented = _documented(obj)
    missing = [p.name for p in params if p.name not in documented]
    assert not missing, f"{name}: parameters not in its Parameters section: {missing}"


@pytest.mark.parametrize("name, cls", FIELDED, ids=[n for n, _ in FIELDED])
def test_every_field_is_explained(name, cls):
    documented = _documented(cls)
    for field in _fields(cls):
        assert field in documented, f"{name}.{field} is not in the class docstring"
        assert documented[field], f"{name}.{field} has no explanation in the class docstring"


SETTINGS_CLASSES = [(n, o) for n, o in FIELDED if n in SETTINGS or n.endswith("Settings")]


def test_the_settings_classes_are_all_checked():
    names = {n for n, _ in SETTINGS_CLASSES}
    assert {"AFOSMCSettings", "STWSMCSettings", "StateFeedbackSettings", "OustaloupSettings",
            "BifurcationSettings", *SETTINGS} <= names


@pytest.mark.parametrize("name, cls", SETTINGS_CLASSES, ids=[n for n, _ in SETTINGS_CLASSES])
def test_settings_state_the_unit_of_every_number(name, cls):
    documented = _documented(cls)
    for f in dataclasses.fields(cls):
        if f.type in ("float", float):
            assert "[" in documented.get(f.name, ""), f"{name}.{f.name}: no unit ([-] if none)"


def test_help_shows_the_field_docs():
    text = inspect.getdoc(sc.AFOSMCSettings)
    assert "lambda1 : float, default 16.0\n    Depth sliding-surface gain" in text
    assert "[1/s^(1+beta)]" in text and "[m/s^2]" in text
    assert "k1 : float, default 100.0" in inspect.getdoc(sc.STWSMCSettings)


def _examples():
    finder = doctest.DocTestFinder(recurse=False)
    tests = []
    for name, obj in PUBLIC:
        module = inspect.getmodule(obj)
        for t in finder.find(obj, name, module=module, globs=vars(module).copy()):
            if t.examples:
                tests.append(t)
    return tests


EXAMPLES = _examples()


@pytest.mark.parametrize("test", EXAMPLES, ids=[t.name for t in EXAMPLES])
def test_examples_run(test):
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    assert runner.failures == 0, f"{test.name}: an example in its docstring fails"
