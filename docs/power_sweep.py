"""The hybrid's comfort against its supply power: the published best ``hybrid-lq`` point of
``docs/fronts.json`` (at passive's wheel load and travel) with its control weight swept (the
weight on the series actuator's reference, the knob that trades rod motion, and so power, for
comfort), beside the fully active LQ's best point, every run on the front's eight held-out road
samples.

    python docs/power_sweep.py            # about two minutes on two cores

Prints a Markdown table: a_w and its change to passive (with the paired standard error over the
samples), RMS dynamic wheel load, dynamic travel and mean supply power (docs/power.md).
"""

from __future__ import annotations

import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

DOCS = Path(__file__).resolve().parent
CONTROL_WEIGHTS = (0.1, 1.0, 3.0, 10.0, 30.0, 100.0)
"""The series actuator's control weights swept, beside the front point's own."""


def main() -> int:
    from hybridsusp_mj.analysis.answer import best_at_passive
    from hybridsusp_mj.analysis.front import front_settings
    from hybridsusp_mj.analysis.tuning import evaluate

    front = json.loads((DOCS / "fronts.json").read_text())
    road, duration = front["road"], front["duration"]
    hybrid = best_at_passive(front, "hybrid:hybrid-lq")
    active = best_at_passive(front, "fully_active:active-lqr")
    cases = [("passive", None, {})]
    own = hybrid["controller_params"].get("control_weight", 0.1)
    cases += [("hybrid", "hybrid-lq", {**hybrid["controller_params"], "control_weight": w})
              for w in sorted({*CONTROL_WEIGHTS, own})]
    cases += [("fully_active", "active-lqr", active["controller_params"])]
    tasks = []
    for configuration, controller, params in cases:
        settings = front_settings(configuration, controller, road=road, duration=duration)
        tasks.append(settings.tasks(params, held_out=True))
    with ProcessPoolExecutor() as pool:
        runs = [list(pool.map(evaluate, batch)) for batch in tasks]
    bad = [run.get("error") for batch in runs for run in batch if "error" in run]
    if bad:
        print(f"power_sweep: a run failed: {bad[0]}", file=sys.stderr)
        return 1
    metrics = [[run["metrics"] for run in batch] for batch in runs]
    passive = np.array([m["body_acc_wk_rms"] for m in metrics[0]])
    print("| controller | control weight | a_w (m/s^2) | vs passive | wheel load (RMS) | travel (mm RMS) "
          "| supply power (W) |")
    print("|---|---|---|---|---|---|---|")
    for (_, controller, params), batch in zip(cases, metrics):
        a_w = np.array([m["body_acc_wk_rms"] for m in batch])
        change = 100.0 * (a_w / passive - 1.0)
        se = np.std(change, ddof=1) / math.sqrt(change.size)
        weight = f"{params.get('control_weight', 0.1):.3g}" if controller else "-"
        print(f"| {controller or 'passive'} | {weight} | {a_w.mean():.3f} | {change.mean():+.1f} ± {se:.1f} % | "
              f"{100 * np.mean([m['wheel_load_ratio_rms'] for m in batch]):.1f} % | "
              f"{1e3 * np.mean([m['deflection_rms'] for m in batch]):.2f} | "
              f"{np.mean([m.get('supply_mean_power', 0.0) for m in batch]):.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
