"""Every figure of the documentation is made by `python docs/make_figures.py` and still shows what
the code gives: the cheap figures' data recomputed against the manifest's digest, the expensive
ones' published JSON against theirs (docs/figures.json)."""

import importlib.util
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

_spec = importlib.util.spec_from_file_location("make_figures", DOCS / "make_figures.py")
make_figures = importlib.util.module_from_spec(_spec)
sys.modules["make_figures"] = make_figures  # its dataclasses look their module up there
_spec.loader.exec_module(make_figures)
MANIFEST = json.loads((DOCS / "figures.json").read_text())
SLOW = {"damper"}  # a validation run: tens of seconds


def test_every_figure_shown_is_made_by_the_command_and_in_the_manifest():
    made = {out for figure in make_figures.FIGURES.values() for out in figure.outputs}
    shown = set()
    for page in [ROOT / "README.md", *DOCS.rglob("*.md")]:
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+\.png)\)", page.read_text()):
            shown.add(Path(target).name)
    assert shown and shown <= made, f"shown but not made: {sorted(shown - made)}"
    assert {p.name for p in DOCS.glob("*.png")} <= made, "a PNG in docs/ that no command makes"
    assert set(MANIFEST) == set(make_figures.FIGURES)
    for name, entry in MANIFEST.items():
        assert entry["outputs"] == list(make_figures.FIGURES[name].outputs)
        assert entry["command"] == f"python docs/make_figures.py {name}"
        assert {"mujoco", "numpy", "matplotlib", "hybridsusp-mj"} <= set(entry["versions"])
        assert all((DOCS / out).is_file() for out in entry["outputs"])


@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.slow] if n in SLOW else [])
                                  for n, f in make_figures.FIGURES.items() if f.cheap])
def test_a_cheap_figure_shows_what_the_code_gives_today(name):
    figure = make_figures.FIGURES[name]
    assert make_figures.digest(figure.data()) == MANIFEST[name]["data_sha256"], (
        f"{', '.join(figure.outputs)} no longer show what the code gives: python docs/make_figures.py {name}")


@pytest.mark.parametrize("name", [n for n, f in make_figures.FIGURES.items() if not f.cheap])
def test_an_expensive_figure_is_drawn_from_the_published_json_it_names(name):
    figure = make_figures.FIGURES[name]
    assert make_figures.digest(figure.data()) == MANIFEST[name]["data_sha256"], (
        f"the JSON behind {', '.join(figure.outputs)} changed: python docs/make_figures.py {name}")
    assert MANIFEST[name]["source"]


def test_the_digest_ignores_last_bit_noise_and_sees_a_visible_change():
    rng = np.random.default_rng(3)
    data = {"f": rng.uniform(0.1, 30.0, 200), "psd": rng.lognormal(-12.0, 2.0, 200), "label": "x"}
    noisy = {**data, "psd": data["psd"] * (1 + 1e-13 * rng.standard_normal(200))}
    moved = {**data, "psd": data["psd"] + 0.02 * data["psd"].max() * (np.arange(200) == 7)}
    assert make_figures.digest(data) == make_figures.digest(noisy)
    assert make_figures.digest(data) != make_figures.digest(moved)
