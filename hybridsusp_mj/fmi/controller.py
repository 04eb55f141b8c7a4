"""A controller given as an FMU (FMI 2.0 or 3.0 co-simulation), run through FMPy:
``--controller fmu:controller.fmu``.

Its variables are matched by name: every input must be a measurement (:data:`MEASURED`), every
output a command (:data:`COMMANDED`; the valve currents as the pair ``damper_current_c`` and
``damper_current_r``), and a parameter named like a field of
:class:`~hybridsusp_mj.control.RigDescription` (``transmission_ratio``, ``sprung_mass`` ...)
gets the rig's value at ``reset``. At each control tick the FMU is given the tick's measurements
and stepped over the control period from the tick; its outputs after the step are the tick's
commands (a sampled controller: what it computes from the inputs at ``t`` holds until the next
tick).
"""

from __future__ import annotations

import math
import shutil
import tempfile
import weakref
from dataclasses import fields
from pathlib import Path

from hybridsusp_mj.control import Commands, Measurements, RigDescription

__all__ = ["FmuController", "MEASURED", "COMMANDED"]

MEASURED = ("body_acc", "wheel_acc", "wheel_travel", "strut_vel", "actuator_pos", "cylinder_pressure",
            "damper_current_c", "damper_current_r", "body_vel", "wheel_vel")
"""Input names of a controller FMU: :class:`~hybridsusp_mj.control.Measurements` (SI units)."""
COMMANDED = ("actuator_reference", "damper_force", "damper_current_c", "damper_current_r", "active_force")
"""Output names of a controller FMU: :class:`~hybridsusp_mj.control.Commands` (SI units)."""

_RIG_FIELDS = {f.name for f in fields(RigDescription) if f.type in ("float", float)}


def _real(variable) -> bool:
    return variable.type in ("Real", "Float64")


class FmuController:
    """A controller plug-in that runs a co-simulation FMU (see the module docstring)."""

    def __init__(self, path: str | Path) -> None:
        from fmpy import read_model_description
        from fmpy.model_description import ValidationError

        self.path = Path(path)
        name = f"controller FMU {self.path}"
        if not self.path.is_file():
            raise ValueError(f"{name} does not exist")
        try:
            md = read_model_description(str(self.path), validate=True)
        except ValidationError as exc:
            raise ValueError(f"{name}: invalid model description: {' '.join(str(exc).split())}") from None
        except Exception as exc:  # a zip without modelDescription.xml, malformed XML
            raise ValueError(f"{name} is not an FMU: {type(exc).__name__}: {exc}") from None
        if md.coSimulation is None:
            raise ValueError(f"{name} has no co-simulation interface (FMI {md.fmiVersion}; model exchange only)")
        if md.fmiVersion not in ("2.0", "3.0"):
            raise ValueError(f"{name}: FMI {md.fmiVersion} is not supported (2.0 or 3.0)")
        self.md = md
        self.inputs = [v for v in md.modelVariables if v.causality == "input"]
        self.outputs_ = [v for v in md.modelVariables if v.causality == "output"]
        for v in self.inputs + self.outputs_:
            if not _real(v):
                raise ValueError(f"{name}: {v.causality} {v.name!r} is {v.type}; the rig exchanges real numbers")
        bad = [v.name for v in self.inputs if v.name not in MEASURED]
        if bad:
            raise ValueError(f"{name}: input(s) {bad} are not measurements; inputs are named from "
                             f"{', '.join(MEASURED)}")
        bad = [v.name for v in self.outputs_ if v.name not in COMMANDED]
        if bad:
            raise ValueError(f"{name}: output(s) {bad} are not commands; outputs are named from {', '.join(COMMANDED)}")
        out = {v.name for v in self.outputs_}
        if not out:
            raise ValueError(f"{name} has no outputs; it must command one of {', '.join(COMMANDED)}")
        if len(out & {"damper_current_c", "damper_current_r"}) == 1:
            raise ValueError(f"{name}: valve currents are commanded as the pair damper_current_c, damper_current_r")
        self._out_names = [v.name for v in self.outputs_]
        self.outputs = tuple(dict.fromkeys("damper_currents" if n.startswith("damper_current") else n
                                           for n in self._out_names))
        """The :class:`Commands` fields it sets (checked against the configuration)."""
        self._rig_parameters = [v for v in md.modelVariables
                                if v.causality == "parameter" and v.name in _RIG_FIELDS and _real(v)]
        self._slave = None
        self._release = None

    def _instantiate(self):
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        folder = extract(str(self.path), tempfile.mkdtemp(prefix="hybridsusp-fmu-"))
        md = self.md
        if md.fmiVersion == "3.0":
            slave = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName="controller")
            slave.instantiate()
            slave.enterInitializationMode(startTime=0.0)
            self._set, self._get = slave.setFloat64, slave.getFloat64
        else:
            slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName="controller")
            slave.instantiate()
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            self._set, self._get = slave.setReal, slave.getReal
        self._release = weakref.finalize(self, _release, slave, folder)
        return slave

    def reset(self, rig: RigDescription) -> None:
        if self._release is not None:  # the last run's instance
            self._release()
        self._slave = slave = self._instantiate()
        self.period = rig.control_period
        if self._rig_parameters:
            self._set([v.valueReference for v in self._rig_parameters],
                      [float(getattr(rig, v.name)) for v in self._rig_parameters])
        slave.exitInitializationMode()
        self._in_refs = [v.valueReference for v in self.inputs]
        self._in_names = [v.name for v in self.inputs]
        self._out_refs = [v.valueReference for v in self.outputs_]

    def update(self, t: float, y: Measurements) -> Commands:
        i_c, i_r = y.damper_currents
        values = {"body_acc": y.body_acc, "wheel_acc": y.wheel_acc, "wheel_travel": y.wheel_travel,
                  "strut_vel": y.strut_vel, "actuator_pos": y.actuator_pos, "cylinder_pressure": y.cylinder_pressure,
                  "damper_current_c": i_c, "damper_current_r": i_r, "body_vel": y.body_vel, "wheel_vel": y.wheel_vel}
        if self._in_refs:
            self._set(self._in_refs, [values[n] for n in self._in_names])
        self._slave.doStep(currentCommunicationPoint=t, communicationStepSize=self.period)
        out = dict(zip(self._out_names, self._get(self._out_refs)))
        for key, value in out.items():
            if not math.isfinite(value):
                raise ValueError(f"controller FMU {self.path}: output {key} is {value} at t={t:.4f} s")
        currents = (out["damper_current_c"], out["damper_current_r"]) if "damper_current_c" in out else None
        return Commands(actuator_reference=out.get("actuator_reference"), damper_force=out.get("damper_force"),
                        damper_currents=currents, active_force=out.get("active_force"))


def _release(slave, folder: str) -> None:
    """The FMU instance terminated and freed, its extracted folder removed."""
    try:
        slave.terminate()
        slave.freeInstance()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
