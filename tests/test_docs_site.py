"""The documentation site builds strictly and offline (a warning or a broken link fails), and every
internal link and anchor of the built pages resolves."""

import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]

MKDOCS = Path(sys.executable).parent / "mkdocs"
pytestmark = [pytest.mark.slow,  # a site build: about 20 s
              pytest.mark.skipif(not MKDOCS.exists() and shutil.which("mkdocs") is None,
                                 reason="mkdocs is not installed: pip install -e '.[docs]'")]


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        for name in ("href", "src"):
            if attrs.get(name):
                self.links.append(attrs[name])


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    mkdocs = Path(sys.executable).parent / "mkdocs"
    proc = subprocess.run([str(mkdocs) if mkdocs.exists() else "mkdocs", "build", "--strict", "-d", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600,
                          env={"PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin", "NO_MKDOCS_2_WARNING": "1",
                               "HOME": str(out)})
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out, proc.stderr


def test_site_builds_strictly_without_warnings(site):
    _, log = site
    assert not re.findall(r"^WARNING", log, re.M), log


def test_every_page_of_the_docs_folder_is_built(site):
    out, _ = site
    pages = sorted(p.relative_to(ROOT / "docs").with_suffix(".html") for p in (ROOT / "docs").rglob("*.md"))
    assert pages and all((out / page).is_file() for page in pages)
    assert not (out / "make_figures.py").exists(), "scripts are not published"
    assert (out / "fronts.json").is_file(), "the published data travels with the figures"


def test_internal_links_and_anchors_of_the_built_site_resolve(site):
    out, _ = site
    parsed = {}
    for html in out.rglob("*.html"):
        parser = _Links()
        parser.feed(html.read_text(errors="replace"))
        parsed[html] = parser
    checked = 0
    for html, parser in parsed.items():
        for link in parser.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith(("mailto:", "data:", "javascript:")):
                continue
            base = out if parts.path.startswith("/") else html.parent  # 404.html's links are from the root
            target = (base / unquote(parts.path).lstrip("/")).resolve() if parts.path else html
            if target.is_dir():
                target = target / "index.html"
            assert target.is_file(), f"{html.relative_to(out)} links to missing {link}"
            if parts.fragment and target.suffix == ".html":
                ids = parsed[target].ids if target in parsed else set()
                assert parts.fragment in ids, f"{html.relative_to(out)} links to missing anchor {link}"
            checked += 1
    assert checked > 100


def test_the_api_reference_is_generated_from_the_docstrings(site):
    out, _ = site
    simulator = (out / "api" / "simulator.html").read_text()
    assert "hybridsusp_mj.simulator.Simulator" in simulator and "SimulationDiverged" in simulator
    scenario = (out / "api" / "scenario.html").read_text()
    assert "run_scenario" in scenario
