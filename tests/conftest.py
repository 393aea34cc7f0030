"""Shared test helpers: tolerances live here, one place per dtype."""

import os
import tempfile

import jax
import numpy as np
import pytest

from codescape.devices import enable_compilation_cache

# One persistent compilation cache per test run, shared by the xdist workers and
# empty at the start of every run (as on a fresh CI machine): a program that
# several tests compile (same task configuration, same shapes) compiles once.
_RUN = os.environ.get("PYTEST_XDIST_TESTRUNUID") or f"serial-{os.getpid()}"
os.environ["CODESCAPE_JAX_CACHE"] = os.path.join(tempfile.gettempdir(), f"codescape-test-jax-cache-{_RUN}")
os.environ["CODESCAPE_JAX_CACHE_MIN_SECONDS"] = "0"  # every program, however small (8% of the run)
enable_compilation_cache()  # the codescape command, run in-process by tests, finds the same settings

#: tolerances per dtype: (rtol, atol)
TOL = {
    "float64": (1e-10, 1e-12),
    "float32": (1e-5, 1e-6),
    # float32 gradients through contact-rich dynamics, relative in norm: round-off
    # differs between batch shapes (different vectorisation) and is amplified over
    # the horizon; measured up to 5e-3 against float64 on a 150-step horizon
    "float32_grad": (2e-2, 0.0),
    # autodiff vs central finite differences (float64, step 1e-6)
    "fd": (1e-4, 1e-7),
}


def assert_close(a, b, kind="float32"):
    rtol, atol = TOL[kind]
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=atol)


def assert_grad_close(a, b, kind="float32_grad"):
    """Gradients agree in norm: ``|a - b| <= rtol |b|``."""
    rtol, _ = TOL[kind]
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    assert np.linalg.norm(a - b) <= rtol * np.linalg.norm(b), np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.fixture
def x64():
    """Run a test in float64."""
    with jax.enable_x64(True):
        yield


@pytest.fixture
def rng():
    """A fresh generator per test: results do not depend on test order."""
    return np.random.default_rng(0)


def run_python(code: str, devices: int = 1, timeout: int = 600) -> str:
    """Run ``code`` in a fresh interpreter with ``devices`` host devices; return stdout."""
    import subprocess
    import sys

    env = dict(os.environ)
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=timeout)
    if r.returncode != 0:
        raise AssertionError(f"subprocess failed:\n{r.stdout}\n{r.stderr}")
    return r.stdout


#: xdist groups of the tests that compile one manipulation task's programs at its small settings
#: (``TaskInfo.small``, batch 16): a group runs on one worker, one test after another, so that
#: the persistent cache hands each program on instead of both workers compiling it at once.
#: Manipulation_216's tests join the smoke study, which compiles its programs too.
GROUPS = {"manipulation_216": "smoke", "manipulation_320": "manipulation_320"}


def grouped(name, *values):
    """``pytest.param(name, *values)`` in task ``name``'s group of :data:`GROUPS`, if it has one."""
    return pytest.param(name, *values, marks=[pytest.mark.xdist_group(GROUPS[name])] if name in GROUPS else [])


def pytest_collection_modifyitems(config, items):
    """Longest first: the smoke study's and the Ray cluster's groups lead, so that on
    two workers neither ends up as the tail of the run."""
    def rank(item):
        m = item.get_closest_marker("xdist_group")
        return {"smoke": 0, "ray": 1}.get(m.args[0] if m and m.args else None, 2)

    items.sort(key=rank)
