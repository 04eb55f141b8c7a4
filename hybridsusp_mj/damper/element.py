"""The damper in the rig: :class:`ContinuouslyVariableDamper`, a force element on the strut."""

from __future__ import annotations

import math

import numpy as np

from hybridsusp_mj.damper import law as kernels
from hybridsusp_mj.damper.maps import DamperMap
from hybridsusp_mj.damper.params import DamperDynamicsParams
from hybridsusp_mj.forces import StepForce

__all__ = ["ContinuouslyVariableDamper"]


class ContinuouslyVariableDamper:
    """The damper as a :class:`~hybridsusp_mj.forces.JointForceElement` on the strut joint.

    The report models it as ``F_d = G_m(s) F_ds(v, i_d)`` and ``i_d = G_el(s) u``: a static
    nonlinear map between two first-order lags. Inputs: valve current commands ``i_c*, i_r*``
    (A, clipped to [0, i_max]); the power electronics' voltage inputs are proportional to the
    currents, so commanding the current is the same up to that gain. States: the two valve
    currents (``G_el``), the damper force ``F_d`` (``G_m`` acting on ``F_ds(v, i)``). Starts
    unpowered: 0 A (hardest), ``F_d = 0``. On the strut slide joint (``q`` = strut length,
    positive = extension) the generalized force is ``-F_d``.

    Step from ``t`` to ``t + h`` (``a = h / T_mech``):

    * currents: exact zero-order-hold solution ``i+ = i* + (i - i*) exp(-h / T_el)``;
    * force: implicit Euler ``F+ = (F + a F_ds(v+, i+)) / (1 + a)``. :meth:`prepare` linearises
      ``F_ds(v+) ~ F_ds(v) + c (v+ - v)`` with the secant slope ``c = F_ds(v, i+) / v >= 0``
      (``dF_ds/dv`` at ``v = 0``). The joint force is then
      ``-F+ = force - damping v+`` with ``force = -(F + a (F_ds(v) - c v)) / (1 + a)
      = -F / (1 + a)`` and ``damping = a c / (1 + a) >= 0``, which MuJoCo integrates
      implicitly, so the hardest setting on a light rod is stable at ``h = 0.5 ms`` and beyond.
      :meth:`commit` then evaluates ``F+`` with the actual new velocity.
    * ``lag=False`` (no ``G_m``, the limit ``a -> inf``): ``F+ = F_ds(v+, i+)``, so
      ``force = 0``, ``damping = c``.

    Why the secant and not the tangent ``dF_ds/dv``: a digressive curve is concave in ``|v|``,
    so the tangent line has an intercept ``F_ds - c v`` of the sign of ``v``. When stiff damping
    on a light mass reverses the velocity within one step, that line gives a force of the wrong
    sign and pumps energy in (a +-1 m/s limit cycle with a 100x harder map at 0.5 ms). The
    secant passes through the origin, so the force over every step is passive; the two differ
    by ``O(h)`` per step, the order of implicit Euler itself.

    The lag stores energy like the spring of a Maxwell element: right after a velocity reversal
    ``F_d v`` is briefly negative; the static map itself is passive.

    The step is the kernels :func:`~hybridsusp_mj.damper.law.damper_prepare` and
    :func:`~hybridsusp_mj.damper.law.damper_commit`; the element owns their ``params``
    (:data:`~hybridsusp_mj.damper.law.ELEMENT`) and ``state``
    (:data:`~hybridsusp_mj.damper.law.STATE`) records, which the compiled run loop advances in
    place (:meth:`kernel_arrays`).
    """

    def __init__(
        self,
        damper_map: DamperMap,
        dynamics: DamperDynamicsParams = DamperDynamicsParams(),
        *,
        joint: str = "strut",
        lag: bool = True,
    ) -> None:
        self.params = np.zeros(1, kernels.ELEMENT)
        self.state = np.zeros(1, kernels.STATE)
        self.map = damper_map
        self.dynamics = dynamics
        self.joint = joint
        self.lag = lag

    @property
    def map(self) -> DamperMap:
        """The static map ``F_ds``."""
        return self._map

    @map.setter
    def map(self, damper_map: DamperMap) -> None:
        law, table = getattr(damper_map, "law", None), getattr(damper_map, "table", None)
        if not (isinstance(law, np.ndarray) and law.dtype == kernels.MAP
                and isinstance(table, np.ndarray) and table.dtype == np.float64):
            raise TypeError(f"{type(damper_map).__name__} has no kernel law: the element needs a "
                            f"map with a 'law' record and 'table' nodes (ParametricDamperMap, "
                            f"TabulatedDamperMap)")
        self._map = damper_map

    @property
    def dynamics(self) -> DamperDynamicsParams:
        """The lags' time constants."""
        return self._dynamics

    @dynamics.setter
    def dynamics(self, dynamics: DamperDynamicsParams) -> None:
        self._dynamics = dynamics
        element = self.params[0]
        element["T_el"], element["T_mech"] = dynamics.T_el, dynamics.T_mech
        element["h"] = math.nan  # the step constants are recomputed at the next step

    @property
    def lag(self) -> bool:
        """Whether the mechanical lag ``G_m`` acts (False: ``F_d = F_ds``)."""
        return bool(self.params[0]["lag"])

    @lag.setter
    def lag(self, lag: bool) -> None:
        self.params[0]["lag"] = bool(lag)

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(map law, map table, params, state)``: the arrays the kernels work on, this
        element's and its map's own (not copies)."""
        return self._map.law, self._map.table, self.params, self.state

    def set_command(self, i_c: float, i_r: float) -> None:
        """Set the valve current commands (A), clipped to [0, i_max]; held until changed."""
        i_c, i_r = float(i_c), float(i_r)
        if not (math.isfinite(i_c) and math.isfinite(i_r)):
            raise ValueError(f"valve current commands must be finite, got {[i_c, i_r]}")
        kernels.damper_set_command(self._map.law, self.state, i_c, i_r)

    def prepare(self, t: float, h: float, q: float, qd: float) -> StepForce:
        """Linearised joint force ``-F_d`` over the step (see the class docstring)."""
        m = self._map
        force, damping = kernels.damper_prepare(m.law, m.table, self.params, self.state,
                                                float(h), float(qd))
        return StepForce(force=force, damping=damping)

    def commit(self, t: float, h: float, q: float, qd: float) -> None:
        """Advance currents and ``F_d`` to ``t + h`` with the new strut velocity ``qd``."""
        m = self._map
        kernels.damper_commit(m.law, m.table, self.params, self.state, float(h), float(qd))

    def signals(self) -> dict[str, float]:
        """F_d, F_ds (N), i_c, i_r and their commands (A), v (m/s), P_diss = F_d v (W)."""
        i_c, i_r, f_d, v, cmd_c, cmd_r = self.get_state()
        return {
            "F_d": f_d,
            "F_ds": kernels.map_force(self._map.law, self._map.table, v, i_c, i_r),
            "i_c": i_c,
            "i_r": i_r,
            "i_c_cmd": cmd_c,
            "i_r_cmd": cmd_r,
            "v": v,
            "P_diss": f_d * v,
        }

    def get_state(self) -> tuple[float, ...]:
        """(i_c, i_r, F_d, v, i_c_cmd, i_r_cmd): the fields of ``state``."""
        return self.state[0].item()

    def set_state(self, state: tuple[float, ...]) -> None:
        """Restore a tuple from :meth:`get_state`."""
        if len(state) != 6 or not all(math.isfinite(x) for x in state):
            raise ValueError(f"state must be 6 finite numbers (see get_state), got {state!r}")
        self.state[0] = tuple(float(x) for x in state)
