"""Deprecated: the study exports moved to :mod:`smartbeam.report.export`, the atomic writes
to :mod:`smartbeam.io.atomic`."""

from .._moved import moved

__getattr__ = moved(__name__, {
    **dict.fromkeys(["write_json", "write_summary", "write_mat", "write_netcdf", "mat_data"],
                    "smartbeam.report.export"),
    **dict.fromkeys(["atomic_write", "atomic_path"], "smartbeam.io.atomic")})
