"""The reproducible stack: the lock (constraints/published.txt) pins the whole dependency closure
within pyproject's bounds, docs/reproducing.md says how to use it, and a written front records
the versions it was made with."""

import json
import re
import tomllib
from importlib.metadata import version
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from hybridsusp_mj.analysis.front_output import write_front
from hybridsusp_mj.versions import STACK, stack_versions

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "constraints" / "published.txt"


def _pins() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        match = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;]+)", line.strip())
        assert match, f"not an exact pin: {line!r}"
        name = canonicalize_name(match.group(1))
        assert name not in pins, f"{name} pinned twice"
        pins[name] = match.group(2)
    return pins


def test_the_lock_pins_every_dependency_within_pyproject_bounds():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = _pins()
    for text in project["dependencies"] + project["optional-dependencies"]["test"]:
        requirement = Requirement(text)
        name = canonicalize_name(requirement.name)
        assert name in pins, f"{requirement.name} is not in the lock"
        assert requirement.specifier.contains(pins[name], prereleases=True), (text, pins[name])
    assert canonicalize_name(project["name"]) not in pins, "the project itself is installed from the tree"


def test_the_reproducing_page_installs_with_the_lock():
    page = (ROOT / "docs" / "reproducing.md").read_text()
    assert 'pip install -c constraints/published.txt -e ".[test]"' in page
    assert "docs/reproducing.md" in LOCK.read_text()


def test_the_recorded_versions_are_the_installed_ones():
    found = stack_versions()
    assert set(found) == {"python", *STACK}
    for name in STACK:
        assert found[name] == version(name)


def test_a_written_front_records_its_versions_and_keeps_the_rest(tmp_path):
    published = json.loads((ROOT / "docs" / "fronts.json").read_text())
    published.pop("versions", None)
    paths = write_front(published, tmp_path)
    written = json.loads(paths["json"].read_text())
    assert written.pop("versions") == stack_versions()
    assert written == published
    assert paths["csv"].read_text().count("\n") == 1 + len(published["points"])
    assert paths["png"].stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["front.csv", "front.json", "front.png"]
