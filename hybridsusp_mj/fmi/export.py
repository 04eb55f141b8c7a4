"""``hybridsusp export-fmu SCENE --out rig.fmu``: the rig as an FMI 3.0 co-simulation FMU
(pythonfmu3; the slave is :mod:`hybridsusp_mj.fmi.rig_slave`, the scenario its parameters' start
values)."""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from dataclasses import asdict
from pathlib import Path

from hybridsusp_mj.atomic_files import write_bytes_atomic
from hybridsusp_mj.scenario import Scenario, scene_configuration

__all__ = ["export_rig_fmu", "cli_export_fmu"]

SLAVE = Path(__file__).with_name("rig_slave.py")


def export_rig_fmu(scenario: Scenario, out: Path) -> Path:
    """Write the rig FMU of ``scenario`` (scene, configuration, actuator mode, estimator, control
    period) to ``out`` (``.fmu``)."""
    try:
        from pythonfmu3 import FmuBuilder
    except ImportError:
        raise ValueError("exporting an FMU needs pythonfmu3: pip install 'hybridsusp-mj[fmi]'") from None

    out = Path(out)
    if out.suffix != ".fmu":
        raise ValueError(f"--out {out} must end in .fmu")
    rig = scenario.make_rig()
    settings = {**asdict(scenario), "configuration": scenario.configuration or scene_configuration(rig),
                "actuator_operating_point": rig.params.actuator_operating_point}
    with tempfile.TemporaryDirectory(prefix="hybridsusp-fmu-") as folder:
        work = Path(folder)
        shutil.copy2(SLAVE, work / SLAVE.name)
        (work / "scenario.json").write_text(json.dumps(settings, indent=1))
        built = FmuBuilder.build_FMU(work / SLAVE.name, dest=work / "out", project_files=[work / "scenario.json"])
        write_bytes_atomic(out, Path(built).read_bytes())
    return out


def cli_export_fmu(args: argparse.Namespace) -> int:
    """The command's handler."""
    scenario = Scenario(scene=args.scene, configuration=args.configuration,
                        actuator_mode=args.actuator_mode or "hydraulic", control_period=args.control_period)
    path = export_rig_fmu(scenario, args.out)
    print(f"rig FMU (FMI 3.0 co-simulation, {scenario.scene}) written to {path}")
    return 0
