"""Independent-joint PID with filtered derivative and torque saturation (docs/models/p001_pid_mpc.md#controllers
C001-PID)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hil.controllers.law import ControlLaw
from hil.controllers.params import Param


class PidLaw(ControlLaw):
    """τ_i = sat(Kp e_i + Ki ∫e_i + Kd D_i) per joint, e_i = ref_i − pos_i, no model.

    Discretisation as Simulink's discrete PID block (docs/models/p001_pid_mpc.md#controllers): forward-Euler integrator
    and the backward-Euler derivative filter D(k) = (D(k−1) + N (e(k) − e(k−1))) / (1 + N Δt). ``anti_windup = "none"``
    is the Simulink default the paper's results come from; ``"clamp"`` stops integrating while the output is saturated
    in the direction the error pushes it.
    """

    name = "pid"
    summary = "Independent-joint PID with filtered derivative, output limit and optional anti-windup"
    # docs/models/p001_pid_mpc.md#controllers Table II gains (Kd of link 2 is PROPOSED = 10), for two joints
    param_specs = (
        Param("positions", ["theta1", "theta2"], "", "position sensors, one per joint; the setpoints read are "
              "<position>_ref", binds=("sensors", "setpoints")),
        Param("commands", ["tau1", "tau2"], "", "command signals written, one per position", binds=("commands",)),
        Param("Kp", [50.0, 30.0], "N·m/rad", "proportional gain per joint (command unit per position unit)"),
        Param("Ki", [20.0, 20.0], "N·m/(rad·s)", "integral gain per joint"),
        Param("Kd", [10.0, 10.0], "N·m·s/rad", "derivative gain per joint"),
        Param("N", 100.0, "1/s", "derivative filter coefficient (pole of the filtered derivative)"),
        Param("limit", 5.0, "N·m", "symmetric output limit per joint (inf: none)"),
        Param("anti_windup", "none", "", "none: integrate always (Simulink's default); clamp: stop integrating "
              "while saturated in the direction the error pushes", choices=("none", "clamp")),
    )

    def __init__(self, params: Mapping[str, Any], period_s: float):
        super().__init__(params, period_s)
        reader = self.param_reader()
        positions = reader.names("positions")
        commands = reader.names("commands")
        n = len(positions)
        if len(commands) != n:
            raise ValueError(f"law 'pid': parameter 'commands' must name one command per position "
                             f"({n}), got {list(commands)!r}")
        self.kp = reader.vector("Kp", n=n, minimum=0.0)
        self.ki = reader.vector("Ki", n=n, minimum=0.0)
        self.kd = reader.vector("Kd", n=n, minimum=0.0)
        self.filter_coeff_per_s = reader.scalar("N", positive=True)
        self.limit = reader.vector("limit", n=n, positive=True, allow_inf=True)
        self.anti_windup = reader.choice("anti_windup")
        reader.finish()

        self.sensor_names = positions
        self.setpoint_names = tuple(f"{p}_ref" for p in positions)
        self.command_names = commands
        integrals = tuple(f"{p}_err_int" for p in positions)
        derivatives = tuple(f"{p}_err_d_filt" for p in positions)
        saturated = tuple(f"{c}_saturated" for c in commands)
        self.internal_names = integrals + derivatives + saturated
        self.internal_groups = {"integrator": integrals, "filter": derivatives, "saturation": saturated}
        self._n = n
        # A handful of joints: the update runs in Python floats, the same IEEE operations in the
        # same order as numpy's elementwise ones (bit-identical outputs) without ~15 numpy calls.
        self._err_int = [0.0] * n
        self._err_d = [0.0] * n
        self._err_prev = [0.0] * n
        self._sat = [False] * n
        self._out = np.zeros(n)
        self._internals = np.zeros(3 * n)
        self._filter_coeff = float(self.filter_coeff_per_s)
        self._dt = float(self.period_s)
        self._d_den = 1.0 + self._filter_coeff * self._dt
        self._joints = list(zip(self.kp.tolist(), self.ki.tolist(), self.kd.tolist(), (-self.limit).tolist(),
                                self.limit.tolist(), strict=True))

    def reset(self, y0: np.ndarray, ref0: np.ndarray) -> None:
        """∫e = 0, D = 0 (docs/models/README.md#scenarios); e(−1) = e(0) so there is no derivative kick at t = 0."""
        n = self._n
        self._err_int[:] = [0.0] * n
        self._err_d[:] = [0.0] * n
        self._err_prev[:] = [r - y for r, y in zip(ref0.tolist(), y0.tolist(), strict=True)]
        self._sat[:] = [False] * n

    def update(self, t_s: float, y: np.ndarray, ref: np.ndarray) -> np.ndarray:
        err_int, err_d, err_prev, sat, out = self._err_int, self._err_d, self._err_prev, self._sat, self._out
        filter_coeff, d_den, dt = self._filter_coeff, self._d_den, self._dt
        clamp = self.anti_windup == "clamp"
        for j, (r, pos, (kp, ki, kd, lo, hi)) in enumerate(zip(ref.tolist(), y.tolist(), self._joints, strict=True)):
            e = r - pos
            # filtered derivative, backward Euler (docs/models/p001_pid_mpc.md#controllers)
            d = ((e - err_prev[j]) * filter_coeff + err_d[j]) / d_den
            err_d[j] = d
            err_prev[j] = e
            # raw output uses the integral up to k−1 (forward-Euler integrator)
            raw = kp * e + ki * err_int[j] + kd * d
            # np.clip's result: the limit beyond it, NaN stays NaN
            o = hi if raw > hi else lo if raw < lo else raw
            out[j] = o
            saturated = sat[j] = raw != o
            step = e * dt
            if clamp and saturated and e * raw > 0.0:
                # conditional integration: frozen while saturated and e pushes further into the limit
                step = 0.0
            err_int[j] += step
        return out

    def internals(self) -> np.ndarray:
        self._internals[:] = self._err_int + self._err_d + self._sat
        return self._internals
