"""The quarter-car test rig: parameters, MJCF loading with MjSpec, and the static operating point.

``models/hybrid_corner.xml`` is the model; :class:`RigParams` holds the parameters that users
change, with their source. :func:`build_rig` loads the MJCF with :class:`mujoco.MjSpec`, applies
the parameters, solves the static operating point at design height and writes it into the model
(spring preload, ram plate height, weight compensation) and into the ``static`` keyframe. The
file holds the same values for the default parameters (written by ``hybridsusp statics --write``,
:mod:`hybridsusp_mj.model_statics`), so that the scenes also rest in plain MuJoCo.

The operating point (see ``models/README.md``): the report's cylinder pressure ``p_c0 = 67 bar`` on
its piston area carries about 3.2 kN, but a 500 kg body on a strut with a transmission ratio of
0.63 needs about 7.9 kN. By default a constant-force support parallel to the strut (an ideal
zero-rate element between top and bottom mount, the MJCF actuator ``strut_support``) carries the
difference, chosen so that the static pressure is exactly ``p_c0``; the tire still carries the
full weight. Set ``strut_support_N=0`` and the spring carries the whole load: the static pressure
then follows from statics (about 164 bar).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np
from scipy.linalg import null_space

from hybridsusp_mj.damper import DamperDynamicsParams, DamperMapParams, DigressiveCurve
from hybridsusp_mj.hydraulics import HydraulicParams
from hybridsusp_mj.resources import model_path

__all__ = ["RigParams", "Rig", "StaticOperatingPoint", "build_rig", "closure_jacobian", "GRAVITY"]

GRAVITY = 9.81
"""Gravitational acceleration (m/s^2), report Table 1."""


MIN_TIMESTEP = 1e-5
"""Finest physics step (s) a rig may ask for (50 times finer than the default)."""


PHYSICAL_RANGES = {
    "chassis_mass": (10.0, 1e4), "upright_mass": (1.0, 1e3), "lower_arm_mass": (0.1, 1e3),
    "upper_arm_mass": (0.1, 1e3), "strut_housing_mass": (0.1, 1e3), "damper_tube_mass": (0.1, 1e3),
    "spring_rate": (1e3, 1e7), "strut_damping": (0.0, 1e6), "tire_stiffness": (1e4, 1e8),
    "tire_damping": (0.0, 1e5), "tire_radius": (0.1, 1.0),
}
"""Values (SI) a rig parameter may take: a quarter car from a light trailer's to a truck's, a
wide margin around the BMW corner's. Past them the static solve, the estimator's design or the
physics step fail with messages that do not name the parameter (or a run diverges at once)."""


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"rig parameter {name} must be a finite number > 0, got {value!r}")


def _damper_curves(values: dict) -> dict:
    """A ``[rig.damper]`` table's curve sub-tables as :class:`DigressiveCurve` s."""
    out = dict(values)
    for name in ("rebound_hard", "rebound_soft", "compression_hard", "compression_soft"):
        if name in out:
            out[name] = _group(f"damper.{name}", out[name], DigressiveCurve, default=getattr(DamperMapParams(), name))
    return out


def _group(name: str, value, kind, convert=None, default=None):
    """A parameter group from its TOML table (a dict of the fields that differ from ``default``,
    else from ``kind()``; ``convert`` turns nested tables into their groups) or as given;
    ValueError in one line naming the group."""
    if isinstance(value, kind):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"rig parameter {name} is a group of parameters ({kind.__name__}): give a table of its "
                         f"fields (TOML [rig.{name}]), got {value!r}")
    unknown = sorted(set(value) - set(kind.__dataclass_fields__))
    if unknown:
        raise ValueError(f"unknown rig parameter(s) {name}.{unknown}; known: {sorted(kind.__dataclass_fields__)}")
    values = convert(value) if convert is not None else value
    for key, item in values.items():
        if not isinstance(item, (DigressiveCurve, int, float)) or isinstance(item, bool):
            raise ValueError(f"rig parameter {name}.{key} must be a number, got {item!r}")
    try:
        return replace(default if default is not None else kind(), **values)
    except ValueError as exc:
        raise ValueError(f"rig parameter {name}: {exc}") from None


@dataclass(frozen=True)
class RigParams:
    """Parameters of the quarter-car rig (SI units). Defaults equal the values in the MJCF.

    Sources: "report" = the technical report, "assumption" = a plausible value for a BMW 7 series
    corner where the report gives none (see models/README.md).
    """

    chassis_mass: float = 487.0
    """Chassis body (kg). With strut housing and rod the sprung mass is 498.9 kg (report: ~500)."""
    upright_mass: float = 64.5
    """Upright, hub, brake, wheel and tire (kg); assumption giving ~70 kg effective unsprung."""
    lower_arm_mass: float = 7.0
    """Lower control arm (kg), assumption."""
    upper_arm_mass: float = 3.0
    """Upper control arm (kg), assumption."""
    strut_housing_mass: float = 2.0
    """Cylinder housing on the top mount (kg), assumption."""
    damper_tube_mass: float = 3.5
    """Damper tube and lower spring seat (kg), assumption."""
    spring_rate: float = 82_000.0
    """Primary spring (N/m), assumption: wheel rate ~32.5 kN/m at ratio 0.63."""
    strut_damping: float = 4_000.0
    """Linear passive strut damping (N s/m) used when no damper model is attached; assumption."""
    tire_stiffness: float = 2.7e5
    """Tire vertical stiffness (N/m), assumption (docs/physics.md section 12)."""
    tire_damping: float = 100.0
    """Tire vertical damping (N s/m), assumption: light damping."""
    tire_radius: float = 0.335
    """Unloaded tire radius (m), assumption (245/50 R18 class tire)."""
    actuator_operating_point: float = 0.0859 / 2
    """Static actuator extension x_r0 (m), assumption: mid-stroke, +-43 mm either way."""
    strut_support_N: float | None = None
    """Constant force of a support parallel to the strut (N, pushing the mounts apart). None:
    chosen so that the static cylinder pressure equals ``hydraulics.p_c0``; 0: the spring and
    the actuator carry the whole load."""
    timestep: float = 0.0005
    """Physics step (s)."""
    hydraulics: HydraulicParams = field(default_factory=HydraulicParams)
    """Hydraulic actuator parameters (report Table 1); the piston area and p_c0 are used here."""
    damper: DamperMapParams = field(default_factory=DamperMapParams)
    """The damper's static map (assumptions); TOML ``[rig.damper]`` with a table per curve
    (``[rig.damper.rebound_hard]`` ...), as ``hybridsusp identify damper`` writes it."""
    damper_dynamics: DamperDynamicsParams = field(default_factory=DamperDynamicsParams)
    """The damper's lags ``T_el``, ``T_mech`` (assumptions); TOML ``[rig.damper_dynamics]``."""

    def __post_init__(self) -> None:
        if isinstance(self.hydraulics, dict):
            unknown = sorted(set(self.hydraulics) - set(HydraulicParams.__dataclass_fields__))
            if unknown:
                raise ValueError(f"unknown rig parameter(s) hydraulics.{unknown}; known: "
                                 f"{sorted(HydraulicParams.__dataclass_fields__)}")
            for key, value in self.hydraulics.items():
                if key == "valve_law":
                    continue  # a name, checked by HydraulicParams
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f"rig parameter hydraulics.{key} must be a number, got {value!r}")
            object.__setattr__(self, "hydraulics", replace(HydraulicParams(), **self.hydraulics))
        if not isinstance(self.hydraulics, HydraulicParams):
            raise ValueError(f"rig parameter hydraulics is a group of parameters (HydraulicParams): give a "
                             f"table of its fields (TOML [rig.hydraulics]), got {self.hydraulics!r}")
        object.__setattr__(self, "damper", _group("damper", self.damper, DamperMapParams, _damper_curves))
        object.__setattr__(self, "damper_dynamics", _group("damper_dynamics", self.damper_dynamics,
                                                           DamperDynamicsParams))
        for name, value in vars(self).items():
            if name not in ("hydraulics", "damper", "damper_dynamics") and not (
                    value is None and name == "strut_support_N") and (
                    isinstance(value, bool) or not isinstance(value, (int, float))):
                raise ValueError(f"rig parameter {name} must be a number, got {value!r}")
        for name in (
            "chassis_mass",
            "upright_mass",
            "lower_arm_mass",
            "upper_arm_mass",
            "strut_housing_mass",
            "damper_tube_mass",
            "spring_rate",
            "tire_stiffness",
            "tire_radius",
            "timestep",
        ):
            _positive(name, getattr(self, name))
        for name in ("strut_damping", "tire_damping"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"rig parameter {name} must be a finite number >= 0, got {value!r}")
        for name, (low, high) in PHYSICAL_RANGES.items():
            if not low <= getattr(self, name) <= high:
                raise ValueError(f"rig parameter {name} must lie in {low:g}..{high:g} (PHYSICAL_RANGES), "
                                 f"got {getattr(self, name)!r}")
        stroke = self.hydraulics.stroke
        if not (0.0 < self.actuator_operating_point < stroke):
            raise ValueError(
                "rig parameter actuator_operating_point must lie inside the stroke "
                f"(0, {stroke}) m, got {self.actuator_operating_point!r}"
            )
        w = self.strut_support_N
        if w is not None and not (math.isfinite(w) and w >= 0):
            raise ValueError(f"rig parameter strut_support_N must be None or >= 0, got {w!r}")
        if not MIN_TIMESTEP <= self.timestep <= 0.002:
            raise ValueError(f"rig parameter timestep must lie in {MIN_TIMESTEP:g}..0.002 s, got {self.timestep!r}")

    def with_overrides(self, **overrides: object) -> "RigParams":
        """A copy with some fields replaced; unknown names raise ValueError."""
        unknown = set(overrides) - set(self.__dataclass_fields__)
        if unknown:
            raise ValueError(
                f"unknown rig parameter(s) {sorted(unknown)}; "
                f"known: {sorted(self.__dataclass_fields__)}"
            )
        return replace(self, **overrides)


@dataclass(frozen=True)
class StaticOperatingPoint:
    """Forces at rest at design height (N, Pa) as solved by :func:`build_rig`."""

    spring_force: float
    """Primary spring compression force."""
    tire_force: float
    """Static wheel load on the ram plate."""
    cylinder_pressure: float
    """Cylinder pressure p_c that holds the spring (Pa)."""
    strut_support: float
    """Force of the constant parallel support along the strut."""


@dataclass(frozen=True)
class Rig:
    """A compiled rig: the MuJoCo model, its parameters and its static operating point."""

    model: mujoco.MjModel
    params: RigParams
    static: StaticOperatingPoint
    qpos_static: np.ndarray
    ctrl_static: np.ndarray
    design_wheel_height: float
    """Wheel centre height above the chassis frame at design height (m)."""

    def make_data(self) -> mujoco.MjData:
        """New MjData at the static keyframe (forward dynamics evaluated)."""
        data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, data, self.model.key("static").id)
        mujoco.mj_forward(self.model, data)
        return data

    @property
    def sprung_mass(self) -> float:
        """Mass moving with the chassis: chassis, strut housing and actuator rod (kg)."""
        p = self.params
        return p.chassis_mass + p.strut_housing_mass + p.hydraulics.m_r


def _apply_params(spec: mujoco.MjSpec, p: RigParams) -> None:
    masses = {
        "chassis": p.chassis_mass,
        "upright": p.upright_mass,
        "lower_arm": p.lower_arm_mass,
        "upper_arm": p.upper_arm_mass,
        "strut_housing": p.strut_housing_mass,
        "damper_tube": p.damper_tube_mass,
        "actuator_rod": p.hydraulics.m_r,
    }
    for body, mass in masses.items():
        b = spec.body(body)
        b.inertia = b.inertia * (mass / b.mass)
        b.mass = mass
    spec.tendon("primary_spring").stiffness[0] = p.spring_rate
    spec.joint("strut").damping[0] = p.strut_damping
    spec.joint("actuator").damping[0] = p.hydraulics.d_r
    spec.joint("actuator").range = [0.0, p.hydraulics.stroke]
    spec.actuator("tire").biasprm[1:3] = [-p.tire_stiffness, -p.tire_damping]
    spec.option.timestep = p.timestep
    patch = spec.site("contact_patch")
    centre = spec.site("wheel_center")
    patch.pos = [centre.pos[0], centre.pos[1], centre.pos[2] - p.tire_radius]


def _solve_statics(model: mujoco.MjModel, p: RigParams) -> StaticOperatingPoint:
    """Forces that hold the rig at rest at design height, by virtual work on the null space of
    the loop-closure constraints (ram fixed)."""
    data = mujoco.MjData(model)
    x0 = p.actuator_operating_point
    data.qpos[model.joint("actuator").qposadr[0]] = x0
    mujoco.mj_forward(model, data)
    dof = {name: model.joint(name).dofadr[0] for name in ("heave", "ram", "actuator", "strut")}
    free = [i for i in range(model.nv) if i != dof["ram"]]
    jac = closure_jacobian(model, data)[1][:, free]
    basis = null_space(jac, rcond=1e-9)
    if basis.shape[1] != 3:
        raise RuntimeError(f"rig linkage should have 3 free motions at rest, found {basis.shape[1]}")

    def on_free(v: np.ndarray) -> np.ndarray:
        return basis.T @ v[free]

    unit = np.zeros(model.nv)
    spring = unit.copy()
    spring[dof["strut"]], spring[dof["actuator"]] = 1.0, -1.0
    cylinder = unit.copy()
    cylinder[dof["actuator"]] = p.hydraulics.A
    support = unit.copy()
    support[dof["strut"]] = 1.0
    moment = _vertical_force_moment(model, data, "contact_patch", "ram_plate_top")
    gravity = on_free(data.qfrc_bias)
    columns = [on_free(spring), on_free(moment)]
    if p.strut_support_N is None:
        columns.append(on_free(support))
        rhs = gravity - p.hydraulics.p_c0 * on_free(cylinder)
        f_spring, f_tire, f_comp = np.linalg.solve(np.column_stack(columns), rhs)
        pressure = p.hydraulics.p_c0
    else:
        columns.append(on_free(cylinder))
        rhs = gravity - p.strut_support_N * on_free(support)
        f_spring, f_tire, pressure = np.linalg.solve(np.column_stack(columns), rhs)
        f_comp = p.strut_support_N
    if f_comp < 0:
        raise ValueError(
            f"the cylinder pressure {p.hydraulics.p_c0 / 1e5:.1f} bar lifts the chassis on its own "
            "(negative strut support); lower hydraulics.p_c0"
        )
    if not p.hydraulics.p_T < pressure < p.hydraulics.p_V:
        raise ValueError(
            f"static cylinder pressure {pressure / 1e5:.1f} bar lies outside tank..supply "
            f"({p.hydraulics.p_T / 1e5:.0f}..{p.hydraulics.p_V / 1e5:.0f} bar); "
            "raise strut_support_N"
        )
    return StaticOperatingPoint(
        spring_force=float(f_spring),
        tire_force=float(f_tire),
        cylinder_pressure=float(pressure),
        strut_support=float(f_comp),
    )


RIG_ELEMENTS = {
    "body": ("chassis", "upright", "lower_arm", "upper_arm", "strut_housing", "damper_tube", "actuator_rod",
             "ram_plate"),
    "joint": ("heave", "ram", "actuator", "strut", "lower_arm_pivot"),
    "site": ("contact_patch", "wheel_center", "ram_plate_top"),
    "actuator": ("tire", "cylinder", "strut_support", "ram", "damper", "active_force"),
    "tendon": ("primary_spring", "strut_axis"),
    "equality": ("actuator_lock",),
    "sensor": ("body_acc", "wheel_acc", "wheel_rel_pos", "actuator_pos", "strut_length", "strut_vel",
               "tire_force", "body_vel", "wheel_vel"),
}
"""The named MJCF elements the rig's code addresses (kind -> names)."""


def _check_elements(spec: mujoco.MjSpec, source: str) -> None:
    """ValueError naming every element of :data:`RIG_ELEMENTS` the model lacks."""
    missing = []
    for kind, names in RIG_ELEMENTS.items():
        plural = {"body": "bodies", "equality": "equalities"}.get(kind, f"{kind}s")
        have = {element.name for element in getattr(spec, plural)}
        missing += [f"{kind} {name!r}" for name in names if name not in have]
    if missing:
        raise ValueError(f"model {source} is not the rig: it lacks {', '.join(missing)}")


def build_rig(params: RigParams | None = None, xml: Path | None = None) -> Rig:
    """Load the rig MJCF, apply ``params`` and set up its static operating point."""
    p = params or RigParams()
    source = str(xml or model_path("hybrid_corner.xml"))
    spec = mujoco.MjSpec.from_file(source)
    _check_elements(spec, source)
    _apply_params(spec, p)
    for key in list(spec.keys):
        spec.delete(key)
    model = spec.compile()
    static = _solve_statics(model, p)

    x0 = p.actuator_operating_point
    spring = spec.tendon("primary_spring")
    free_length = static.spring_force / p.spring_rate - x0
    # Deadband above the free length: the coil sits loose in its seats and never pulls.
    spring.springlength = [free_length, free_length + SPRING_SLACK_RANGE]
    patch_z = _site_z(model, "contact_patch", x0)
    plate = spec.body("ram_plate")
    plate.pos = [plate.pos[0], plate.pos[1], patch_z + static.tire_force / p.tire_stiffness]
    spec.equality("actuator_lock").data[0] = x0

    model = spec.compile()
    qpos = model.qpos0.copy()
    qpos[model.joint("actuator").qposadr[0]] = x0
    ctrl = np.zeros(model.nu)
    ctrl[model.actuator("cylinder").id] = static.cylinder_pressure * p.hydraulics.A
    ctrl[model.actuator("strut_support").id] = static.strut_support
    # The ram servo's setpoint that holds the plate at its height under the static wheel load
    # (plain MuJoCo; the simulator prescribes the ram instead).
    ram = model.actuator("ram").id
    ctrl[ram] = static.tire_force / model.actuator_gainprm[ram, 0]
    spec.add_key(name="static", qpos=qpos, ctrl=ctrl)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    wheel_z = float(data.site("wheel_center").xpos[2] - data.body("chassis").xpos[2])
    return Rig(
        model=model,
        params=p,
        static=static,
        qpos_static=qpos,
        ctrl_static=ctrl,
        design_wheel_height=wheel_z,
    )


SPRING_SLACK_RANGE = 1.0
"""Extension (m) beyond the free length over which the primary spring stays slack: the coil
sits in its seats and can lose contact at full rebound, but never pulls."""

CLOSURES = ("upper_ball_joint", "strut_bottom_mount")
"""Equality constraints that close the linkage loops (the actuator lock is not one)."""


def closure_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Residuals and Jacobian (rows x nv) of the loop-closure constraints, from MuJoCo's
    constraint rows (``efc_pos``, ``efc_J``) after ``mj_forward``."""
    ids = [model.equality(name).id for name in CLOSURES]
    n = data.nefc
    rows = (data.efc_type[:n] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & np.isin(data.efc_id[:n], ids)
    jac = data.efc_J[: n * model.nv].reshape(n, model.nv)[rows]
    return data.efc_pos[:n][rows].copy(), jac.copy()


def _vertical_force_moment(model: mujoco.MjModel, data: mujoco.MjData, site: str, ref: str) -> np.ndarray:
    """Generalized force of a unit upward force on ``site`` reacting on ``ref`` (the tire)."""
    jac_site, jac_ref = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac_site, None, model.site(site).id)
    mujoco.mj_jacSite(model, data, jac_ref, None, model.site(ref).id)
    return jac_site[2] - jac_ref[2]


def _site_z(model: mujoco.MjModel, site: str, actuator_x: float) -> float:
    data = mujoco.MjData(model)
    data.qpos[model.joint("actuator").qposadr[0]] = actuator_x
    mujoco.mj_kinematics(model, data)
    return float(data.site(site).xpos[2])
