"""Every docstring example of the three packages runs as a doctest.

Modules are found by walking the packages, so a new module's examples are run without a
change here; a module whose source shows an example (``>>>``) must yield doctests, so an
example that doctest cannot see (a typo in its prompt, a private object) fails too.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import agents
import detectors
import uasfault_env

PACKAGES = (uasfault_env, detectors, agents)


def _module_names() -> list[str]:
    names = []
    for package in PACKAGES:
        names.append(package.__name__)
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            names.append(info.name)
    return sorted(names)


def _has_examples(name: str) -> bool:
    spec = importlib.util.find_spec(name)
    assert spec is not None and spec.origin is not None
    return ">>>" in Path(spec.origin).read_text(encoding="utf-8")


EXAMPLE_MODULES = [name for name in _module_names() if _has_examples(name)]


def test_the_packages_have_examples() -> None:
    assert {"uasfault_env", "uasfault_env.faults", "detectors.ukf",
            "agents.pid"} <= set(EXAMPLE_MODULES)


@pytest.mark.parametrize("name", EXAMPLE_MODULES)
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module) if t.examples]
    assert tests, f"{name} shows '>>>' but doctest finds no example in it"
    for test in tests:
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
