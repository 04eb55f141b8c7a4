"""The README's and the Python API page's examples run as written, the guides' links resolve, and
progress reporting does not change a run."""

import re
from pathlib import Path

import pytest

from hybridsusp_mj.scenario import Scenario, run_scenario

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_example(path: Path, heading: str) -> str:
    text = path.read_text()
    section = text[text.index(heading) :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.parametrize("page, heading", [("README.md", "## Python API"), ("docs/python-api.md", "# Python API")])
def test_python_api_example_runs(page, heading):
    code = _python_example(README.parent / page, heading)
    namespace: dict = {}
    exec(compile(code, page, "exec"), namespace)
    result = namespace["result"]
    assert result.metrics["body_acc_wk_rms"] > 0
    assert namespace["acc"].shape == result.recording.time.shape


def test_readme_controller_example_runs_as_a_plug_in(tmp_path):
    """The tour's plug-in controller, saved as the file it names, runs on the rig: both valves at
    zero current, the hardest setting, softens nothing."""
    plugin = tmp_path / "my_controller.py"
    plugin.write_text(_python_example(README, "### Write a controller"))
    road, duration = "iso:C:20", 1.5
    hard = run_scenario(Scenario(scene="semi_active", road=road, duration=duration,
                                 controller=f"{plugin}:StiffDamper"), out_root=None)
    default = run_scenario(Scenario(scene="semi_active", road=road, duration=duration), out_root=None)
    assert hard.metrics["body_acc_wk_rms"] > default.metrics["body_acc_wk_rms"]


def test_progress_reporting_leaves_the_trajectory_unchanged():
    scenario = Scenario(scene="hybrid", road="iso:C:20", duration=1.2)
    fractions = []
    with_progress = run_scenario(scenario, out_root=None, progress=fractions.append)
    plain = run_scenario(scenario, out_root=None)
    assert with_progress.metrics == plain.metrics
    assert (with_progress.recording["body_acc"] == plain.recording["body_acc"]).all()
    assert fractions[-1] == 1.0 and fractions == sorted(fractions)


def test_a_diverging_run_leaves_a_marked_partial_folder(tmp_path, monkeypatch):
    """A state that turns NaN mid-run stops it; the folder stays NAME.partial with the signals
    recorded so far and the reason, and the error names the folder."""
    import numpy as np

    from hybridsusp_mj.roads import FadeIn
    from hybridsusp_mj.simulator import SimulationDiverged

    original = FadeIn._displacement

    def road_breaks_at_0_6_s(self, t):
        return np.where(np.asarray(t) >= 0.6, np.nan, original(self, t))

    monkeypatch.setattr(FadeIn, "_displacement", road_breaks_at_0_6_s)
    scenario = Scenario(scene="passive", road="iso:C:20", duration=1.0)
    with pytest.raises(SimulationDiverged, match="partial results in") as info:
        run_scenario(scenario, out_root=tmp_path / "out", progress=lambda f: None)
    (folder,) = (tmp_path / "out").iterdir()
    assert folder.name.endswith(".partial")
    assert "mjWARN_BADQPOS (joint 'ram')" in (folder / "DIVERGED.txt").read_text()
    rows = (folder / "signals.csv").read_text().splitlines()
    assert 500 <= len(rows) - 1 <= 601, "the 0.6 s before the failure are kept"
    assert info.value.recording.time[-1] == pytest.approx(0.6, abs=2e-3)


def test_scenario_json_of_a_result_folder_re_runs_identically(tmp_path):
    scenario = Scenario(scene="semi_active", road="bump:height=0.03,length=0.5,speed=5,start=1.2", duration=2.0)
    first = run_scenario(scenario, out_root=tmp_path)
    again = Scenario.from_toml(first.folder / "scenario.json")
    assert again == scenario
    assert run_scenario(again, out_root=None).metrics == first.metrics


ROOT = README.parent
PHYSICS = ROOT / "docs" / "physics.md"
GUIDES = (README, ROOT / "models" / "README.md", *sorted((ROOT / "docs").rglob("*.md")))


def test_the_guides_point_only_at_files_in_the_repository():
    """README, the documentation pages and the model's README read on their own (on GitHub as on
    the site): no path out of the repository, and every relative link or image is there."""
    for guide in GUIDES:
        text = guide.read_text()
        prose = re.sub(r"^    .*$", "", re.sub(r"```.*?```", "", text, flags=re.S), flags=re.M)  # not code
        outside = re.findall(r"(?:^|[\s(`'\"])(\.\./\S*)", prose, re.M)
        assert not outside, f"{guide.name} points outside the repository: {outside}"
        for target in re.findall(r"\]\(([^)\s]+)\)", prose):
            path = target.split("#")[0]
            if path and "://" not in path:
                assert (guide.parent / path).exists(), f"{guide.name} links to missing {target}"


def test_references_to_the_physics_page_name_its_equations_and_sections():
    text = PHYSICS.read_text()
    equations = [int(n) for n in re.findall(r"^ +\(P(\d+)\)", text, re.M)]
    assert equations == list(range(1, len(equations) + 1)), "P1, P2, ... numbered in order, each once"
    sections = {int(n) for n in re.findall(r"^## (\d+)\. ", text, re.M)}
    sources = [*(g for g in GUIDES if g != PHYSICS), *ROOT.glob("hybridsusp_mj/**/*.py"),
               *ROOT.glob("controllers/*.py"), *ROOT.glob("tests/*.py")]
    cited = 0
    for source in sources:
        for match in re.finditer(r"physics\.md`?\)?,? ?(.{0,40})", source.read_text()):
            after = match.group(1)
            for n in re.findall(r"\bP(\d+)\b", after):
                assert 1 <= int(n) <= len(equations), f"{source.name}: P{n} is not on the physics page"
                cited += 1
            for group in re.findall(r"sections? ((?:\d+(?:, | and )?)+)", after):
                for n in re.findall(r"\d+", group):
                    assert int(n) in sections, f"{source.name}: section {n} is not on the physics page"
                    cited += 1
    for n in re.findall(r"\bsections? (\d+)", text):
        assert int(n) in sections, f"physics.md refers to its section {n}, which it lacks"
    assert cited > 10
