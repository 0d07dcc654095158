"""The outcome of a time simulation: :class:`SimResult`."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr, array_text, num
from ..errors import ConfigError

__all__ = ["SimResult"]


@dataclass(frozen=True, eq=False, repr=False)
class SimResult(SummaryRepr, Frozen):
    """Time histories of a sampled-data simulation (SI units); arrays are read-only.

    Row k of every history is the sample at ``time[k] = k * dt``. Forces and applied voltages
    of row k are held over [time[k], time[k+1]).

    Attributes
    ----------
    time : ndarray (n_t,)
        s.
    displacement, rotation : ndarray (n_t, n_nodes)
        Transverse displacement w (m) and section rotation theta (rad) at every node of the
        simulated model, constrained ones included (as zeros).
    tip : ndarray (n_t,)
        w at ``tip_node``: the free end of a cantilever, the midspan node otherwise.
    sensor : ndarray (n_t, n_patches)
        What the controller measures (the plant's measurement on the simulated structure).
    voltage, voltage_command : ndarray (n_t, n_patches)
        Applied (clipped to +-``voltage_limit``) and commanded actuator voltages (V).
    saturated_fraction : float
        Fraction of samples in which at least one actuator is clipped.
    saturated_fraction_per_patch : ndarray (n_patches,)
        Fraction of samples in which each actuator is clipped.
    energy : ndarray (n_t,)
        Stored mechanical energy (kinetic + strain) of the simulated structure (J).
    dissipated : ndarray (n_t,)
        Energy dissipated by structural damping since t = 0 (J), integrated exactly over each
        step.
    unmodelled_energy : ndarray (n_t,)
        Stored energy in the simulated model's modes beyond the design model's (index >=
        the design model's number of coordinates); zero when both are the same model.
    stable : bool or None
        Whether the linear sampled-data closed loop (without saturation) is asymptotically
        stable (spectral radius < 1); None when not checked.
    spectral_radius : float or None
        Its spectral radius.
    dt : float
    nodes : ndarray (n_nodes,)
        x coordinate of every node (m).
    tip_node : int
    voltage_limit : float
        inf when unlimited.
    diverged_at : float or None
        Time at which the response left the floating-point range (histories are NaN after
        it), None if it did not.
    sampling_note : str
        Non-empty when a continuous controller has a pole beyond the Nyquist frequency
        pi/dt (kept, not residualized): the histories are then those of the sampled loop,
        which can differ a lot from the continuous one (a :class:`SamplingWarning` was
        issued as well).
    """

    time: np.ndarray
    displacement: np.ndarray
    rotation: np.ndarray
    tip: np.ndarray
    sensor: np.ndarray
    voltage: np.ndarray
    voltage_command: np.ndarray
    saturated_fraction: float
    saturated_fraction_per_patch: np.ndarray
    energy: np.ndarray
    dissipated: np.ndarray
    unmodelled_energy: np.ndarray
    stable: bool | None
    spectral_radius: float | None
    dt: float
    nodes: np.ndarray
    tip_node: int
    voltage_limit: float
    diverged_at: float | None = None
    sampling_note: str = ""

    def _history(self, name: str) -> np.ndarray:
        v = getattr(self, name, None) if isinstance(name, str) and not name.startswith(
            "_") else None
        if not isinstance(v, np.ndarray) or v.ndim == 0 or v.shape[0] != self.time.size or (
                name == "time"):
            names = [f.name for f in fields(self) if f.name != "time"
                     and isinstance(getattr(self, f.name), np.ndarray)
                     and getattr(self, f.name).shape[:1] == self.time.shape]
            raise ConfigError("name", name, f"must be one of the time histories {names}")
        return v

    def peak(self, name: str = "tip"):
        """Largest absolute value of a history over time (per column for 2-D ones).

        Examples
        --------
        >>> import smartbeam as sb
        >>> r = sb.simulate(sb.assemble(sb.paper_beam()), sb.Impulse(), t_end=0.5, dt=1e-3)
        >>> round(float(r.peak("tip")) * 1e3, 2)  # mm
        2.71
        """
        v = np.abs(self._history(name)).max(axis=0)
        return float(v) if v.ndim == 0 else v

    def rms(self, name: str = "tip"):
        """Root mean square of a history over time (per column for 2-D ones)."""
        v = np.sqrt(np.mean(np.square(self._history(name)), axis=0))
        return float(v) if v.ndim == 0 else v

    def _summary(self) -> Summary:
        t = self.time
        n = int(t.size)
        stab = {True: "stable", False: "UNSTABLE", None: "not checked"}.get(self.stable, "?")
        rho = "" if self.spectral_radius is None else \
            f" (spectral radius {num(self.spectral_radius, 6)})"
        s = Summary(f"SimResult: {n} samples, dt = {num(self.dt)} s, t_end = "
                    f"{num(t[-1] if n else 0.0)} s, {self.nodes.size} nodes")
        lim = "unlimited" if not np.isfinite(self.voltage_limit) else \
            f"+-{num(self.voltage_limit)} V"
        s.text(f"Tip (node {self.tip_node}) peak {num(self.peak('tip'))} m, RMS "
               f"{num(self.rms('tip'))} m; voltage limit {lim}, saturated in "
               f"{num(100 * self.saturated_fraction, 3)} % of the samples; sampled-data "
               f"closed loop {stab}{rho}.")
        if self.sampling_note:
            s.row("sampling_note", self.sampling_note)
        if self.diverged_at is not None:
            s.row("diverged_at", f"{num(self.diverged_at)} s (histories are NaN after it)")
        for name, unit in (("tip", "m"), ("displacement", "m"), ("rotation", "rad"),
                           ("sensor", ""), ("voltage", "V"), ("voltage_command", "V"),
                           ("energy", "J"), ("dissipated", "J"), ("unmodelled_energy", "J")):
            s.row(name, array_text(getattr(self, name), t, unit=unit, at_unit="s"))
        s.row("saturated/patch", array_text(self.saturated_fraction_per_patch, mode="max"))
        return s
