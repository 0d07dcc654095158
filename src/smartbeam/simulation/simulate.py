"""Time simulation of a smart beam under load, with a saturating sampled-data controller.

The structure is integrated exactly between samples (zero-order hold of forces and voltages,
exact modal exponentials); a continuous controller is ZOH-discretized (its measured input held
over the step, no computational delay: u_k = C_K xi_k + D_K y_k uses y_k); the commanded
voltages are clipped to +-``voltage_limit`` before they reach the actuators. Without
saturation the result is the discretized closed loop exactly. See ``docs/simulation.md``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .._threads import with_blas_threads
from ..beam.model import StructuralModel
from ..beam.spec import check_number
from ..errors import ConfigError
from ..systems.plant import GeneralizedPlant
from ..systems.plant import plant as make_plant
from . import _engine
from ._controller import controller_arrays
from ._discretize import controller_zoh, discrete_controller, modal_exact
from ._load_input import load_input
from ._structure import check_compatible, initial_state, measurement_rows, modal_structure
from .loads import WhiteNoise
from .result import SimResult

__all__ = ["SimResult", "simulate", "simulate_many", "SamplingWarning", "default_dt",
           "sampling_note"]

STEPS_PER_PERIOD = 20
MAX_STEPS = 20_000_000
MAX_VALUES = 400_000_000        # n_t * (stored columns): about 3 GB of float64
STABILITY_MAX_STATES = 3000


class SamplingWarning(UserWarning):
    """The sample time is too long for a controller pole (beyond the Nyquist frequency)."""


def _positive(name, v, allow_none=False):
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) or (
            not math.isfinite(float(v))) or v <= 0:
        raise ConfigError(name, v, "must be a finite number > 0")
    return float(v)


def _limit(v) -> float:
    if v is None:
        return math.inf
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) or (
            math.isnan(float(v))) or v <= 0:
        raise ConfigError("voltage_limit", v, "must be > 0 (volts), or None / inf for no limit")
    return float(v)


def default_dt(plant, controllers=()) -> float:
    """About 20 steps per period of the fastest design mode and controller pole (s).

    Examples
    --------
    >>> import smartbeam as sb
    >>> P = sb.plant(sb.assemble(sb.paper_beam()).reduced(2))
    >>> round(default_dt(P) * 1e3, 4)  # ms: 1/20 of the 20.78 Hz mode's period
    2.4066
    """
    design = plant.model
    w = 2 * np.pi * float(design.natural_frequencies(design.n_coords)[-1])
    for K in controllers:
        if K is not None and K.dt == 0 and K.A.size:
            w = max(w, float(np.abs(np.linalg.eigvals(K.A)).max()))
    return 2 * np.pi / (STEPS_PER_PERIOD * w)


def sampling_note(K, dt) -> str:
    """Why the sampled loop of the continuous controller ``K`` at ``dt`` may not represent
    the continuous one (a pole beyond the Nyquist frequency pi/dt), or "" if nothing.

    Examples
    --------
    >>> import numpy as np
    >>> from smartbeam.systems._ss import as_arrays
    >>> K = as_arrays((-np.eye(1) * 1e4, np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))))
    >>> sampling_note(K, 1e-3)[:40]
    'controller pole at |s| = 1e+04 rad/s, be'
    >>> sampling_note(K, 1e-4)
    ''
    """
    if K is None or getattr(K, "dt", 0) != 0 or not np.asarray(K.A).size:
        return ""
    fast = float(np.abs(np.linalg.eigvals(K.A)).max())
    if fast <= math.pi / dt:
        return ""
    return (f"controller pole at |s| = {fast:.4g} rad/s, beyond the Nyquist frequency "
            f"pi/dt = {math.pi / dt:.4g} rad/s of dt = {dt:.4g} s: the response is the "
            "sampled loop's, which can differ a lot from the continuous one")


def _check_nyquist(note: str, name):
    if note:
        warnings.warn(f"{name}: {note}; use a smaller dt (dt=None chooses one)",
                      SamplingWarning, stacklevel=3)


class _Setup:
    """What every controller of one simulate/simulate_many call shares."""

    def __init__(self, model, load, plant, t_end, dt, voltage_limit, x0, sensor_noise,
                 controllers, fast_poles="keep"):
        if not isinstance(model, StructuralModel):
            raise ConfigError("model", type(model).__name__, "must be a StructuralModel")
        if plant is None:
            plant = make_plant(model)
        elif not isinstance(plant, GeneralizedPlant):
            raise ConfigError("plant", type(plant).__name__,
                              "must be a GeneralizedPlant (sb.plant(...)) or None")
        check_compatible(plant.model, model)
        self.model, self.plant, self.design = model, plant, plant.model
        self.t_end = _positive("t_end", t_end)
        self.limit = _limit(voltage_limit)
        self.K = {k: controller_arrays(K, plant, f"controllers[{k!r}]" if k is not None
                                       else "controller") for k, K in controllers.items()}
        if fast_poles not in ("keep", "residualize"):
            raise ConfigError("fast_poles", fast_poles, 'must be "keep" or "residualize"')
        self.residualize = fast_poles == "residualize"
        self.dt = self._dt(dt)
        self.n_steps = int(math.floor(self.t_end / self.dt * (1 + 1e-12)))
        if self.n_steps < 1:
            raise ConfigError("t_end", t_end, f"must be at least one step dt = {self.dt:g} s")
        if self.n_steps > MAX_STEPS:
            raise ConfigError("dt", self.dt, f"t_end / dt = {self.n_steps} steps exceeds "
                              f"{MAX_STEPS}; use a larger dt or a shorter t_end")
        n_cols = 2 * model.n_nodes + 3 * model.n_patches + 4
        if (self.n_steps + 1) * n_cols > MAX_VALUES:
            raise ConfigError("t_end", t_end, f"{self.n_steps + 1} samples of {n_cols} "
                              "histories would not fit in memory; use a larger dt or a "
                              "shorter t_end")
        self.ms = modal_structure(model)
        self.signals, self.Fm = load_input(load, self.design, model, self.ms, self.n_steps,
                                           self.dt)
        self.noise = self._noise(sensor_noise)
        self.s0 = initial_state(model, self.ms, x0)
        rows, kind = measurement_rows(model, self.ms, plant.measurement)
        self.Cy = np.zeros((plant.ny, 2 * self.ms.n))
        if kind == "q":
            self.Cy[:, 0::2] = rows / self.ms.omega
        else:
            self.Cy[:, 1::2] = rows
        self.Bm = self.ms.phi.T @ model.actuator_matrix
        self.Phi, self.gam, self.Wdiss = modal_exact(self.ms.omega, self.ms.c, self.dt)
        all_nodes = list(range(model.n_nodes))
        self.maps = (model.output_matrix(all_nodes, "w") @ self.ms.phi,
                     model.output_matrix(all_nodes, "theta") @ self.ms.phi)
        self.m_design = self.ms.n if model is self.design else min(self.design.n_coords,
                                                                     self.ms.n)

    def _dt(self, dt):
        discrete = {K.dt for K in self.K.values() if K is not None and K.dt > 0}
        if len(discrete) > 1:
            raise ConfigError("controllers", sorted(discrete),
                              "discrete controllers must share one sample time")
        if dt is None:
            if discrete:
                return discrete.pop()
            return default_dt(self.plant, () if self.residualize else self.K.values())
        dt = _positive("dt", dt)
        if discrete and abs(dt - next(iter(discrete))) > 1e-9 * dt:
            raise ConfigError("dt", dt, f"differs from the discrete controller's sample time "
                              f"{next(iter(discrete))}")
        return dt

    def _noise(self, sensor_noise):
        if sensor_noise is None:
            return None
        ny, n_t = self.plant.ny, self.n_steps + 1
        if isinstance(sensor_noise, WhiteNoise):
            return self.plant.sensor_noise * sensor_noise.samples(n_t, ny)
        try:
            a = np.asarray(sensor_noise, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError("sensor_noise", type(sensor_noise).__name__,
                              "must be a WhiteNoise or an array") from None
        if a.shape != (n_t, ny) or not np.all(np.isfinite(a)):
            raise ConfigError("sensor_noise", a.shape,
                              f"must be a finite array of shape ({n_t}, {ny}) (units of y)")
        return a

    def discretize(self, name, K, form):
        cut = math.pi / self.dt if self.residualize else None
        self.note = "" if cut is not None else sampling_note(K, self.dt)
        _check_nyquist(self.note, "controller" if name is None else f"controller {name!r}")
        if K is None:
            ctrl = None
        elif K.dt > 0:
            ctrl = discrete_controller(K.A, K.B, K.C, K.D)
        else:
            ctrl = controller_zoh(K.A, K.B, K.C, K.D, self.dt, form, cut)
        return _engine.build(self.Phi, self.gam, self.Bm, self.Cy, ctrl)

    def stability(self, d, check):
        if not check:
            return None, None
        if d.nK == 0 and not np.any(d.Dk):
            ev = np.linalg.eigvals(self.Phi) if self.ms.n else np.zeros(1)
        elif d.N <= STABILITY_MAX_STATES:
            ev = np.linalg.eigvals(_engine.closed_loop_matrix(d))
        else:
            return None, None
        rho = float(np.abs(ev).max())
        return bool(rho < 1.0), rho

    def result(self, out, bad_at, stable, rho):
        ny = self.plant.ny
        n_t = self.n_steps + 1
        cmd = out["yu"][:, ny:]
        volt = np.clip(cmd, -self.limit, self.limit)
        with np.errstate(invalid="ignore"):
            clipped = np.abs(cmd) > self.limit
        tip = self.model.tip_node
        diss = np.cumsum(out["diss_step"])
        return SimResult(
            time=self.dt * np.arange(n_t), displacement=out["displacement"],
            rotation=out["rotation"], tip=out["displacement"][:, tip].copy(),
            sensor=out["yu"][:, :ny].copy(), voltage=volt, voltage_command=cmd.copy(),
            saturated_fraction=float(clipped.any(axis=1).mean()),
            saturated_fraction_per_patch=clipped.mean(axis=0), energy=out["energy"],
            dissipated=diss, unmodelled_energy=out["unmodelled"],
            stable=False if bad_at is not None else stable, spectral_radius=rho, dt=self.dt,
            nodes=np.array(self.model.nodes), tip_node=tip, voltage_limit=self.limit,
            diverged_at=None if bad_at is None else float(bad_at * self.dt),
            sampling_note=getattr(self, "note", ""))

    def run(self, name, K, check_stability, time_limit, form):
        d = self.discretize(name, K, form)
        check = (self.model is not self.design) if check_stability is None else bool(
            check_stability)
        stable, rho = self.stability(d, check)
        out, bad_at = _engine.run(d, self.s0, self.signals, self.Fm, self.noise, self.n_steps,
                                  self.limit, self.Wdiss, self.ms.omega, self.gam, self.maps,
                                  self.m_design, time_limit)
        if bad_at is not None:
            warnings.warn(f"the closed loop diverged at t = {bad_at * self.dt:.4g} s "
                          "(histories are NaN after it): it is unstable", stacklevel=3)
        return self.result(out, bad_at, stable, rho)


def _check_run_options(time_limit, form) -> None:
    if time_limit is not None:
        check_number("time_limit", time_limit, unit="s, or None: no limit")
    if form not in ("auto", "modal", "dense"):
        raise ConfigError("controller_form", form, 'must be "auto", "modal" or "dense"')


@with_blas_threads
def simulate(model, load, controller=None, plant=None, t_end=5.0, dt=None,
             voltage_limit=500.0, x0=None, *, sensor_noise=None, check_stability=None,
             time_limit=600.0, controller_form="auto", fast_poles="keep") -> SimResult:
    r"""Simulate a smart beam under ``load``, optionally with a saturating feedback controller.

    The structure ``model`` is integrated in its modal coordinates with the exact zero-order
    hold over each step (any dt is stable for the structure); a continuous controller is
    ZOH-discretized; the commanded voltages u_k = C_K xi_k + D_K y_k are clipped to
    +-``voltage_limit`` and held over the step. Controllers are in positive feedback,
    u = K y (python-control's ``lft`` convention), as returned by :func:`~smartbeam.h2syn`
    and :func:`~smartbeam.hinfsyn`.

    Parameters
    ----------
    model : StructuralModel
        The simulated structure. It may be finer than the plant's model (a "truth" model
        for spillover studies): the plant then only defines what the sensors measure.
    load : Impulse, Sinusoid, PeriodicImpulse, WhiteNoise, array, list of them, or None
        Transverse nodal forces (N). An array is the force per step: shape (n_steps,) for a
        force on the tip node, (n_steps, n_nodes) for one column per node of the design model
        (n_steps + 1 rows are accepted; the last is unused). A list superposes loads. Node
        numbers refer to the design (plant) model and are mapped to ``model`` by coordinate.
    controller : control.StateSpace, (A, B, C, D), gain matrix (nu x ny), or None
        Inputs named like the plant's measurements ``y[i]``, outputs like its controls
        ``u[i]`` (any order). A discrete-time StateSpace is used as it is (dt must match).
    plant : GeneralizedPlant, optional
        Defines the measurement, the signal names and ``sensor_noise``'s scale; default
        ``sb.plant(model)``.
    t_end : float
        Simulated time (s); the samples are t_k = k dt <= t_end.
    dt : float, optional
        Sample time (s). Default: 20 steps per period of the fastest mode of the *design*
        model and of the fastest controller pole (a :class:`SamplingWarning` is issued when a
        controller pole lies beyond the Nyquist frequency pi/dt).
    voltage_limit : float or None
        Actuator saturation (V); None or inf for none. The paper's patches take +-500 V.
    x0 : array or (array, array), optional
        Initial generalized displacements q0 (and velocities) of ``model``; controller
        states start at zero.
    sensor_noise : WhiteNoise or array (n_t, n_patches), optional
        Sensor noise added to y: a WhiteNoise's unit samples are scaled by
        ``plant.sensor_noise`` (the D21 scale); an array is used as given (units of y).
        Not simulated by default.
    check_stability : bool, optional
        Compute the spectral radius of the linear sampled-data loop; default: only when
        ``model`` is not the plant's model (spillover runs).
    time_limit : float or None
        Wall-time bound (s); :class:`~smartbeam.ConvergenceError` when exceeded.
    controller_form : {"auto", "modal", "dense"}
        Real modal form (O(n_K) per step) when its eigenvectors are well conditioned.
    fast_poles : {"keep", "residualize"}
        ``"residualize"`` replaces the (stable) controller modes faster than the Nyquist
        frequency pi/dt by their static gain (singular perturbation: exact at DC, accurate
        well below those poles), and the default dt then follows the design model only. H2
        and H-infinity controllers of a lightly regularized plant have estimator poles far
        above the structure's modes (1.6e7 rad/s for ``sb.plant(sb.assemble(
        sb.paper_beam()))``); keeping them needs dt ~ 1e-8 s.

    Returns
    -------
    SimResult

    Raises
    ------
    ConfigError
        Bad arguments: dt <= 0, t_end < dt, a node that does not exist, NaN, mismatched
        controller signals, a truth model without the design's patches.

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> model = sb.assemble(sb.paper_beam())
    >>> free = sb.simulate(model, sb.Impulse(force=7.0), t_end=1.0, dt=5e-5)
    >>> dvf = sb.simulate(model, sb.Impulse(force=7.0), controller=100 * np.eye(4),
    ...                   t_end=1.0, dt=5e-5)  # direct velocity feedback (collocated)
    >>> round(free.rms("tip") / dvf.rms("tip"), 2), float(dvf.peak("voltage").max())
    (1.67, 500.0)

    References
    ----------
    Franklin, Powell & Workman, *Digital Control of Dynamic Systems* (1998), ch. 4 and 6
    (ZOH equivalents, sampled-data loops); Van Loan, IEEE TAC 23 (1978) 395-404.
    """
    _check_run_options(time_limit, controller_form)
    s = _Setup(model, load, plant, t_end, dt, voltage_limit, x0, sensor_noise,
               {None: controller}, fast_poles)
    return s.run(None, s.K[None], check_stability, time_limit, controller_form)


@with_blas_threads
def simulate_many(model, load, controllers, plant=None, t_end=5.0, dt=None,
                  voltage_limit=500.0, x0=None, **options) -> dict[str, SimResult]:
    """Simulate several controllers under the same load samples and the same time steps.

    Parameters
    ----------
    controllers : dict
        Name -> controller (None for the uncontrolled beam), e.g.
        ``{"none": None, "H2": r2.K, "Hinf": rinf.K}``.
    **options
        As for :func:`simulate` (``sensor_noise``, ``check_stability``, ``time_limit``,
        ``controller_form``, ``fast_poles``). The default dt is the smallest over all
        controllers.

    Returns
    -------
    dict of str to SimResult

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> model = sb.assemble(sb.paper_beam())
    >>> runs = sb.simulate_many(model, sb.WhiteNoise(seed=1),
    ...                         {"none": None, "dvf": 100 * np.eye(4)}, t_end=1.0, dt=5e-5)
    >>> round(runs["none"].rms("tip") / runs["dvf"].rms("tip"), 1)
    1.4
    """
    if not isinstance(controllers, dict) or not controllers:
        raise ConfigError("controllers", type(controllers).__name__,
                          "must be a non-empty dict of name -> controller (or None)")
    bad = set(options) - {"sensor_noise", "check_stability", "time_limit", "controller_form",
                          "fast_poles"}
    if bad:
        raise ConfigError("options", sorted(bad), "unknown keyword arguments")
    _check_run_options(options.get("time_limit", 600.0), options.get("controller_form", "auto"))
    noise = options.get("sensor_noise")
    s = _Setup(model, load, plant, t_end, dt, voltage_limit, x0, noise, dict(controllers),
               options.get("fast_poles", "keep"))
    return {name: s.run(name, s.K[name], options.get("check_stability"),
                        options.get("time_limit", 600.0), options.get("controller_form", "auto"))
            for name in controllers}
