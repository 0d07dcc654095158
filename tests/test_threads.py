"""The library owns its BLAS threads: same numbers whatever the environment, the caller's
setting restored, safe from several threads at once."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import smartbeam as sb
from smartbeam._threads import ENV_VAR, blas_threads, configured_threads
from smartbeam.errors import ConfigError

# one mu-analysis (robust stability of an H2 loop on a 2-mode beam), printed as exact reprs
CHILD = r"""
import json
import smartbeam as sb
model = sb.assemble(sb.paper_beam()).reduced(2)
up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3, stiffness=0.1))
m = sb.robstab(up, sb.h2syn(sb.plant(model)).K)
print(json.dumps([repr(x) for x in (*m.margin, m.critical_frequency, m.peak_upper,
                                    float(m.upper.sum()))]))
"""


def _blas_threads() -> set[int]:
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def _child(env_threads: str | None) -> list[str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", ENV_VAR)}
    if env_threads is not None:
        env["OPENBLAS_NUM_THREADS"] = env_threads
    p = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True,
                       timeout=300, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def _analysis():
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    return up, sb.h2syn(sb.plant(model)).K


def test_openblas_num_threads_does_not_change_the_numbers():
    """Bit-identical: the same code path runs with the library's thread count either way."""
    assert _child(None) == _child("2")


def test_the_callers_setting_is_restored_and_used_inside():
    up, K = _analysis()
    seen = []
    with threadpool_limits(limits=2, user_api="blas"):
        with blas_threads():
            seen.append(_blas_threads())
        after = _blas_threads()
    assert seen == [{1}]
    assert after == {2}


def test_concurrent_analyses_in_threads_give_the_serial_numbers():
    up, K = _analysis()
    serial = sb.robstab(up, K)
    out: dict = {}

    def work(i):
        out[i] = sb.robstab(up, K)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert sorted(out) == [0, 1]
    for m in out.values():
        assert m.margin == serial.margin
        assert m.critical_frequency == serial.critical_frequency
    assert not any(t.is_alive() for t in threads)


def test_the_knob(monkeypatch):
    monkeypatch.setenv(ENV_VAR, "3")
    assert configured_threads() == 3
    monkeypatch.setenv(ENV_VAR, "off")
    assert configured_threads() is None
    monkeypatch.delenv(ENV_VAR)
    assert configured_threads() == 1
    monkeypatch.setenv(ENV_VAR, "zero")
    with pytest.raises(ConfigError, match=ENV_VAR):
        configured_threads()
