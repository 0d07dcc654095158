"""smartbeam: robust vibration control of smart (piezoelectric) beams.

The public API is flat: ``import smartbeam as sb`` then ``sb.paper_beam()``, ``sb.assemble``,
``sb.plant``, ``sb.h2syn``, ``sb.hinfsyn``, ``sb.mussv``, ... Names are loaded lazily, so
``import smartbeam`` itself loads only numpy-free metadata; heavy dependencies (python-control,
matplotlib, pydantic, dask, xarray) are imported only by the functions that need them.

Examples
--------
>>> import smartbeam as sb
>>> model = sb.assemble(sb.paper_beam(n_elements=4))
>>> round(float(model.natural_frequencies(1)[0]), 3)  # Hz
3.311
"""

from __future__ import annotations

import importlib

from ._version import __version__

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    # errors
    "SmartBeamError": "smartbeam.errors",
    "ConfigError": "smartbeam.errors",
    "AssumptionError": "smartbeam.errors",
    "InfeasibleError": "smartbeam.errors",
    "ConvergenceError": "smartbeam.errors",
    "Failure": "smartbeam.errors",
    # physics
    "Material": "smartbeam.beam.spec",
    "PiezoMaterial": "smartbeam.beam.spec",
    "PiezoPatch": "smartbeam.beam.spec",
    "RayleighDamping": "smartbeam.beam.spec",
    "ModalDamping": "smartbeam.beam.spec",
    "SmartBeam": "smartbeam.beam.spec",
    "paper_beam": "smartbeam.beam.paper",
    "assemble": "smartbeam.beam.assembly",
    "StructuralModel": "smartbeam.beam.model",
    # systems
    "GeneralizedPlant": "smartbeam.systems.plant",
    "plant": "smartbeam.systems.plant",
    "lft": "smartbeam.systems.lft",
    "star": "smartbeam.systems.lft",
    "hinfnorm": "smartbeam.systems.norms",
    "h2norm": "smartbeam.systems.norms",
    "freqresp": "smartbeam.systems.freqresp",
    # synthesis
    "AssumptionReport": "smartbeam.synthesis.assumptions",
    "check_assumptions": "smartbeam.synthesis.assumptions",
    "H2Result": "smartbeam.synthesis.h2",
    "h2syn": "smartbeam.synthesis.h2",
    "HinfResult": "smartbeam.synthesis.hinf",
    "hinfsyn": "smartbeam.synthesis.hinf",
    "mixsyn": "smartbeam.synthesis.mixsyn",
    "best_sensitivity": "smartbeam.synthesis.sensitivity_limit",
    "ReducedController": "smartbeam.synthesis.reduce",
    "reduce": "smartbeam.synthesis.reduce",
    # mu-synthesis and worst-case gain (issue #15)
    "musyn": "smartbeam.design.musyn",
    "MusynResult": "smartbeam.design.result",
    "wcgain": "smartbeam.design.wcgain",
    "WorstCaseGain": "smartbeam.design.wcgain",
    "musynperf": "smartbeam.design.perf_margin",
    "PerformanceMargin": "smartbeam.design.perf_margin",
    "SensitivityLimit": "smartbeam.synthesis.sensitivity_limit",
    # robustness
    "RealRepeated": "smartbeam.systems.blocks",
    "ComplexRepeated": "smartbeam.systems.blocks",
    "ComplexFull": "smartbeam.systems.blocks",
    "MuBounds": "smartbeam.robust.mu",
    "mussv": "smartbeam.robust.mu",
    "MuResponse": "smartbeam.robust.mu_response",
    "mu_response": "smartbeam.robust.mu_response",
    "ParametricUncertainty": "smartbeam.systems.uncertain",
    "UncertainPlant": "smartbeam.systems.uncertain",
    "uncertain_plant": "smartbeam.systems.uncertain",
    "PhysicalUncertainty": "smartbeam.systems.physical",
    "PhysicalUncertainPlant": "smartbeam.systems.physical_plant",
    "StabilityMargin": "smartbeam.robust.margins",
    "robstab": "smartbeam.robust.margins",
    "RobustPerformance": "smartbeam.robust.performance",
    "robust_performance": "smartbeam.robust.performance",
    "SampledRobustness": "smartbeam.robust.sampling",
    "sample_robustness": "smartbeam.robust.sampling",
    # simulation
    "Impulse": "smartbeam.simulation.loads",
    "Sinusoid": "smartbeam.simulation.loads",
    "PeriodicImpulse": "smartbeam.simulation.loads",
    "WhiteNoise": "smartbeam.simulation.loads",
    "SimResult": "smartbeam.simulation.simulate",
    "simulate": "smartbeam.simulation.simulate",
    "simulate_many": "smartbeam.simulation.simulate",
    "paper_loads": "smartbeam.simulation.loads",
    # study
    "Study": "smartbeam.study.spec",
    "paper_study": "smartbeam.study.spec",
    "StudyResult": "smartbeam.study.result",
    "run_study": "smartbeam.study.run",
    "load_study": "smartbeam.io.study_config",
    "load_beam": "smartbeam.io.config",
    # sweeps
    "run_sweep": "smartbeam.sweep.run",
    "load_sweep": "smartbeam.sweep.spec",
    "SweepSpec": "smartbeam.sweep.spec",
    # extras
    "sigma": "smartbeam.systems.freqresp",
    "MuScalings": "smartbeam.robust.mu",
    "certify_axis": "smartbeam.robust.mu_interval",
    "AxisCertificate": "smartbeam.robust.mu_interval",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'smartbeam' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
