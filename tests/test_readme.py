"""The README's Python example runs as written, and progress reporting does not change a run."""

import re
from pathlib import Path

from hybridsusp_mj.scenario import Scenario, run_scenario

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_api_example_runs():
    text = README.read_text()
    section = text[text.index("## Python API") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    result = namespace["result"]
    assert result.metrics["body_acc_wk_rms"] > 0
    assert namespace["acc"].shape == result.recording.time.shape


def test_progress_reporting_leaves_the_trajectory_unchanged():
    scenario = Scenario(scene="hybrid", road="iso:C:20", duration=1.2)
    fractions = []
    with_progress = run_scenario(scenario, out_root=None, progress=fractions.append)
    plain = run_scenario(scenario, out_root=None)
    assert with_progress.metrics == plain.metrics
    assert (with_progress.recording["body_acc"] == plain.recording["body_acc"]).all()
    assert fractions[-1] == 1.0 and fractions == sorted(fractions)
