"""The hardware between the controller and the vehicle: servos, rate limits, transport delay.

:class:`Hardware` describes it; :func:`~supercav_ctrl.loop.assembly.closed_loop` wires it
(``closed_loop(ctrl, hardware=Hardware(bandwidth=20, rate=5, delay=0.002))``) as two
blocks between the controller's commands and the plant:

===========  ==============================================================================
block        what it is
===========  ==============================================================================
``delay``    the transport delay of both commands: a Padé approximation of order
             ``pade_order`` per surface in a continuous loop (a ``StateSpace``: a new delay
             is new matrices of the same pattern, no recompilation), an exact shift
             register of ``delay/Ts`` samples in a sampled-data loop
``actuator`` the commands times ``gain``, clipped at the deflection limits, then a servo per
             surface (:func:`servo_law`): second order, natural frequency 2 pi
             ``bandwidth``, damping ``damping``, its rate within ``rate`` exactly; its
             frequency, damping and rate limit are python-control parameters
             (``actuator_bandwidth``, ``actuator_damping``, ``actuator_rate``)
===========  ==============================================================================

``hardware=None`` (or an ideal ``Hardware()``) builds the loop of earlier versions: the
clip alone, every number unchanged.  In a sampled-data loop the servo is integrated by RK4
over each sample like the plant, and the plant sees the fin where the servo is at the
sample instant, held over the sample (half a sample of extra lag: 0.5 ms at 1 ms).

A sampled-data loop may add seeded sensor noise (``noise={"z": 0.01}``): a ``sensor``
block between the vehicle and the controller adds white Gaussian noise of the given standard
deviation to each named signal, a new number each sample (``{signal}_measured`` in the
record).  The numbers come from Park and Miller's minimal standard generator (x <- 48271 x
mod 2**31 - 1, exact in double precision) through the Box-Muller transform, written once
over ``ops``: every engine draws the same numbers, bit for bit in the generator's state.
A continuous loop refuses noise (white noise has no meaning for an ODE solver).
"""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np

from ..controllers.common import ActuatorLimits, saturate
from ..model.discretize import rk4_discretize
from ..model.errors import InputError, check_number
from ..model.fielddoc import Replaceable, document_fields
from ..model.lawsys import LawSystem

__all__ = ["Hardware", "RANGES", "servo_law", "actuator_block", "delay_block",
           "noise_block", "SERVO_PARAMS", "ACTUATOR_PARAMS", "SENSED", "NOISE_MAX"]

#: Allowed values of each field of :class:`Hardware`: (lowest, highest, unit, lowest allowed).
RANGES = {"bandwidth": (0.0, 1000.0, "Hz", False), "damping": (0.05, 5.0, "-", True),
          "rate": (0.0, 1000.0, "rad/s", False), "delay": (0.0, 0.5, "s", True),
          "pade_order": (1, 12, "-", True), "gain": (0.0, 100.0, "-", False)}

#: The signals sensor noise may be added to, and the largest standard deviation of each
#: (z [m], w [m/s], theta [rad], q [rad/s]).
SENSED = ("z", "w", "theta", "q")
NOISE_MAX = 10.0
#: Park-Miller's generator: multiplier and modulus (48271 * modulus < 2**53: exact).
_A, _M = 48271.0, 2147483647.0

#: The servo's python-control parameters, by the field of :class:`Hardware` they hold.
SERVO_PARAMS = {"bandwidth": "actuator_bandwidth", "damping": "actuator_damping",
                "rate": "actuator_rate"}

#: The actuator's python-control parameters of the deflection limits [rad], fin and cavitator
#: (``ActuatorLimits.delta_e_max``, ``delta_c_max``).
ACTUATOR_PARAMS = ("actuator_delta_e_max", "actuator_delta_c_max")


@document_fields
@dataclasses.dataclass(frozen=True)
class Hardware(Replaceable):
    """Servos, rate limits and transport delay of both surfaces (default: ideal).

    Every field is validated at construction (the error names it, its value and the
    allowed range, :data:`RANGES`); :meth:`replace` gives a variant.

    Examples
    --------
    >>> hw = Hardware(bandwidth=20.0, rate=5.0)
    >>> round(hw.omega, 3), hw.replace(delay=0.002).delay
    (125.664, 0.002)
    """

    bandwidth: float | None = None
    """Servo natural frequency f_n [Hz] (omega_n = 2 pi f_n, the -3 dB bandwidth at damping
    1/sqrt(2)); None: ideal, each surface is at its clipped command at once."""
    damping: float = 0.7
    """Servo damping ratio zeta [-]."""
    rate: float | None = None
    """Servo rate limit |d delta/dt| <= rate on each surface [rad/s] (None: unlimited; needs
    a bandwidth)."""
    delay: float = 0.0
    """Transport delay from the controller's commands to the servos [s] (Padé in a continuous
    loop, a whole number of samples in a sampled-data loop)."""
    pade_order: int = 5
    """Order of the Padé approximation of the delay in a continuous loop [-]."""
    gain: float = 1.0
    """Gain on both commands before the deflection limits [-] (the gain-margin check)."""
    noise: tuple = ()
    """Sensor noise of a sampled controller: standard deviation of each sensed signal,
    ``{"z": 0.01, "theta": 0.001}`` [signal's unit] (white Gaussian, new each sample; stored
    as sorted pairs)."""
    seed: int = 0
    """Seed of the sensor noise [-] (the same seed gives the same numbers on every engine)."""

    def __post_init__(self):
        for name, (lo, hi, unit, closed) in RANGES.items():
            v = getattr(self, name)
            if v is None and name in ("bandwidth", "rate"):
                continue
            check_number(f"Hardware.{name}", v, lo, hi, integer=name == "pade_order",
                         open_low=not closed, unit=unit)
        noise = self.noise.items() if isinstance(self.noise, dict) else self.noise
        object.__setattr__(self, "noise", tuple(sorted((str(k), v) for k, v in noise)))
        for name, sd in self.noise:
            if name not in SENSED:
                raise InputError(f"Hardware.noise: no sensed signal {name!r}; noise may be "
                                 f"added to {', '.join(SENSED)}")
            check_number(f"Hardware.noise[{name!r}]", sd, 0, NOISE_MAX)  # standard deviation
        check_number("Hardware.seed", self.seed, 0, 2 ** 32, integer=True, strict=True,
                     open_high=True)
        if self.rate is not None and self.bandwidth is None:
            raise InputError(f"Hardware.rate = {self.rate!r} rad/s needs a servo: give "
                             f"Hardware.bandwidth [Hz] too")

    def as_dict(self) -> dict:
        """Plain dictionary of the fields (for ``metadata.json``)."""
        return {**dataclasses.asdict(self), "noise": dict(self.noise)}

    @property
    def ideal(self) -> bool:
        """No servo, no delay, unit gain: the loop of earlier versions."""
        return self.bandwidth is None and self.delay == 0 and self.gain == 1 and not self.noise

    @property
    def omega(self) -> float | None:
        """Servo natural frequency omega_n = 2 pi bandwidth [rad/s] (None: no servo)."""
        return None if self.bandwidth is None else 2.0 * math.pi * self.bandwidth


def servo_law(command, x, omega, zeta, rate, ops):
    """``(update, position)`` of one servo: states ``x = (delta, delta_rate)``, ``command`` the
    clipped command [rad]; delta'' = 2 zeta omega (sat(omega/(2 zeta) (command - delta),
    +-rate) - delta'): linear second order within the rate limit, and |delta'| <= rate
    stays true (at delta' = rate, delta'' <= 0)."""
    wanted = ops.fmax(-rate, ops.fmin(rate, omega / (2.0 * zeta) * (command - x[0])))
    return [x[1], 2.0 * zeta * omega * (wanted - x[1])], x[0]


def actuator_block(hw: Hardware | None, delta_max: ActuatorLimits, dt=0, substeps: int = 10):
    """The ``actuator`` block: commands ``delta_e_cmd, delta_c_cmd`` times the gain of ``hw``,
    clipped at ``delta_max``, then the servos (states ``delta_e, delta_e_rate, delta_c,
    delta_c_rate`` [rad, rad/s]); outputs the surfaces ``delta_e, delta_c`` [rad].  In a
    sampled-data loop (``dt`` > 0) the servos are integrated by RK4 in ``substeps`` steps.

    The limits are the python-control parameters :data:`ACTUATOR_PARAMS`; a ``hw`` adds the
    gain ``actuator_gain`` and the servo's :data:`SERVO_PARAMS`.  ``hw`` None: the ideal
    actuator of a loop without hardware, the clip alone (no gain)."""
    servo = hw is not None and hw.bandwidth is not None
    params = dict(zip(ACTUATOR_PARAMS, delta_max.as_tuple(), strict=True))
    if hw is not None:
        params["actuator_gain"] = hw.gain
    if servo:
        params.update({SERVO_PARAMS["bandwidth"]: hw.bandwidth,
                       SERVO_PARAMS["damping"]: hw.damping,
                       SERVO_PARAMS["rate"]: math.inf if hw.rate is None else hw.rate})

    def numeric(p):
        out = {"delta_max": ActuatorLimits(*(p[k] for k in ACTUATOR_PARAMS)).as_tuple()}
        if hw is not None:
            out["gain"] = hw.replace(gain=p["actuator_gain"]).gain
        if servo:
            rate = p[SERVO_PARAMS["rate"]]
            h = hw.replace(bandwidth=p[SERVO_PARAMS["bandwidth"]],
                           damping=p[SERVO_PARAMS["damping"]],
                           rate=None if rate == math.inf else rate)
            out.update(omega=h.omega, zeta=float(h.damping), rate=float(rate))
        return out

    def law(t, x, u, p, ops):
        cmd = saturate(u if hw is None else [p["gain"] * u[0], p["gain"] * u[1]],
                       p["delta_max"], ops)
        if not servo:
            return (), cmd
        (upd_e, de), (upd_c, dc) = (servo_law(cmd[i], x[2 * i:2 * i + 2], p["omega"], p["zeta"],
                                              p["rate"], ops) for i in range(2))
        return [*upd_e, *upd_c], (de, dc)

    block = LawSystem(law, inputs=["delta_e_cmd", "delta_c_cmd"], outputs=["delta_e", "delta_c"],
                      states=["delta_e", "delta_e_rate", "delta_c", "delta_c_rate"] if servo
                      else [], params=params, numeric=numeric,
                      structure=("actuator",) if hw is None else ("hardware-actuator", servo),
                      dt=0 if servo else dt, name="actuator")
    return rk4_discretize(block, dt, substeps) if servo and dt else block


def delay_block(hw: Hardware, dt=0) -> ct.StateSpace:
    """The ``delay`` block of ``hw`` (``hw.delay`` > 0): inputs ``delta_e_cmd, delta_c_cmd``,
    outputs ``delta_e_late, delta_c_late`` [rad].

    Continuous (``dt`` = 0): the Padé approximation of order ``pade_order`` per surface,
    realized at a delay of 1 s and scaled in time (A/tau, B/tau), so that every delay has
    the same pattern of nonzeros.  Sampled (``dt`` = Ts): a shift register of delay/Ts
    samples; a delay that is not a whole number of samples is an ``InputError``.
    """
    if dt:
        n = hw.delay / dt
        k = round(n)
        if k < 1 or abs(n - k) > 1e-9 * n:
            raise InputError(f"Hardware.delay = {hw.delay!r} s is not a whole number of "
                             f"samples of Ts = {dt:g} s: give a multiple of it (e.g. "
                             f"{max(k, 1) * dt:g} s)")
        A, B, C, D = np.eye(k, k=-1), np.eye(k, 1), np.eye(1, k, k - 1), np.zeros((1, 1))
    else:
        unit = ct.ss(ct.tf(*ct.pade(1.0, int(hw.pade_order))))
        A, B, C, D = unit.A / hw.delay, unit.B / hw.delay, unit.C, unit.D
    n = A.shape[0]
    both = [np.kron(np.eye(2), M) for M in (A, B, C, D)]  # one per surface, block-diagonal
    return ct.ss(*both, inputs=["delta_e_cmd", "delta_c_cmd"],
                 outputs=["delta_e_late", "delta_c_late"],
                 states=[f"{s}[{i}]" for s in ("delta_e", "delta_c") for i in range(n)],
                 name="delay", dt=dt)


def noise_block(hw: Hardware, dt: float) -> LawSystem:
    """The ``sensor`` block of ``hw`` (``hw.noise`` not empty) in a loop sampled at ``dt``:
    inputs the noisy signals, outputs ``{signal}_measured``, one generator state per signal
    (its offset from the signal's seed, so the loop starts at zero).  The standard deviations
    are python-control parameters ``noise_{signal}``, the seed ``noise_seed`` (a new seed
    is new numbers of the same compiled loop)."""
    names = [n for n, _ in hw.noise]
    params = {**{f"noise_{n}": sd for n, sd in hw.noise}, "noise_seed": hw.seed}

    def numeric(p):
        seed = check_number("noise_seed", p["noise_seed"], 0, 2 ** 32, integer=True, open_high=True)
        first = np.random.SeedSequence(seed).generate_state(len(names)) % (_M - 1) + 1
        return {"sd": tuple(float(p[f"noise_{n}"]) for n in names),
                "first": tuple(float(v) for v in first)}

    def law(t, x, u, p, ops):
        update, out = [], []
        for i in range(len(names)):
            s1 = ops.fmod(_A * ops.fmod(x[i] + p["first"][i], _M), _M)
            s2 = ops.fmod(_A * s1, _M)
            gauss = ops.sqrt(-2.0 * ops.log(s1 / _M)) * ops.cos(2.0 * math.pi * s2 / _M)
            out.append(u[i] + p["sd"][i] * gauss)
            update.append(ops.fmod(s2 - p["first"][i] + _M, _M))
        return update, out

    return LawSystem(law, inputs=names, outputs=[f"{n}_measured" for n in names],
                     states=[f"noise_{n}" for n in names], params=params, numeric=numeric,
                     structure=("hardware-sensor", tuple(names)), dt=dt, name="sensor")
