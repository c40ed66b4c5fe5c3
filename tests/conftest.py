"""Shared test setup: float64, strict dtype promotion, and the databases the tests use."""

import os

os.environ.setdefault("CAPYTAINE_PROGRESS_BAR", "False")
# The command line's persistent compilation cache stays off: the suite measures a newcomer's first run
# (the cache has its own test, tests/test_compile_cache.py, in subprocesses).
os.environ["FPVJAX_COMPILATION_CACHE"] = "0"

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "standard")

#: The two xdist workers share one JAX compilation cache, created empty for this run and removed after it, so a
#: program that both compile (the reference model's simulation, its sensitivities) is compiled once: the newcomer's
#: first run, with nothing carried over from an earlier one.  JAX writes entries without a lock; an entry the other
#: worker reads half-written fails to decompress, which JAX reports as a warning and answers by compiling
#: (``jax_raise_persistent_cache_errors`` is off).
SHARED_JAX_CACHE = "FPVJAX_TEST_SHARED_JAX_CACHE"
if os.environ.get(SHARED_JAX_CACHE) and os.environ.get("PYTEST_XDIST_WORKER"):
    jax.config.update("jax_compilation_cache_dir", os.environ[SHARED_JAX_CACHE])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def pytest_configure(config):
    """The controller of an xdist run makes the shared cache before it starts the workers (they inherit it)."""
    if getattr(config, "workerinput", None) is None and config.getoption("numprocesses", None):
        import tempfile

        config._fpvjax_jax_cache = tempfile.mkdtemp(prefix="fpvjax-test-jax-")
        os.environ[SHARED_JAX_CACHE] = config._fpvjax_jax_cache


#: The longest files first (seconds of test time on the 2-core machine, ``--durations=0`` summed per file), so
#: xdist's loadfile scheduling hands the long ones out early and the short ones fill the end of both workers
#: (longest-processing-time order); any other file keeps its place after them.
LONGEST_FILES = ("test_discover.py", "test_calibrate.py", "test_sweep.py", "test_mooring_lm.py", "test_time_domain.py",
                 "test_nonlinear_field.py", "test_implicit.py", "test_nonlinear_waves.py", "test_decay_cli.py",
                 "test_element_jacobians.py", "test_compile_overlap.py", "test_large_arrays.py",
                 "test_fpv_connectors.py", "test_drift.py", "test_statics_modal.py", "test_cases.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: each file's own order is kept


def pytest_unconfigure(config):
    path = getattr(config, "_fpvjax_jax_cache", None)
    if path:
        import shutil

        shutil.rmtree(path, ignore_errors=True)
        os.environ.pop(SHARED_JAX_CACHE, None)

@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    """Tests never read or write the user's cache."""
    monkeypatch.setenv("FPVJAX_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="session")
def db():
    """The shipped hydrodynamic database of the reference 3x2 array (no BEM run)."""
    from fpvjax.hydro import shipped_database

    return shipped_database()


@pytest.fixture(scope="session")
def array():
    from fpvjax.array import default_array

    return default_array()


@pytest.fixture(scope="session")
def single_db():
    """A single reference pontoon solved alone by capytaine (6 mm panels, 0.2 s to 3 s)."""
    from fpvjax.array import lattice_array
    from fpvjax.hydro import HydroSettings, compute_database

    arr = lattice_array(1, 1, mooring=False)
    settings = HydroSettings(panel_size=0.006, omegas=tuple(np.linspace(2 * np.pi / 3.0, 2 * np.pi / 0.2, 40)),
                             headings_deg=(0.0,), drift=False)
    return arr, compute_database(arr, settings, progress=False)


#: Where the slow proofs that take a ``proof_record`` keep their figures (docs/discovery.md's table is generated
#: from it): ``FPVJAX_PROOF_RECORD=benchmarks/results/discovery_proofs.json python -m pytest -m slow -n 0 ...``.
PROOF_RECORD = "FPVJAX_PROOF_RECORD"


@pytest.fixture
def proof_record(request):
    """``proof_record(key, **figures)``: the test's figures, written with its outcome when it finishes (only when
    ``FPVJAX_PROOF_RECORD`` names a JSON file)."""
    rows = request.node.__dict__.setdefault("_proof_rows", {})

    def put(key: str, **figures):
        rows[key] = figures

    return put


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    rows, target = item.__dict__.get("_proof_rows"), os.environ.get(PROOF_RECORD)
    if report.when != "call" or not rows or not target:
        return
    import datetime
    import json

    path = os.path.abspath(target)
    data = json.loads(open(path).read()) if os.path.exists(path) else {"proofs": {}}
    for key, figures in rows.items():
        data["proofs"][key] = {**figures, "test": item.nodeid, "outcome": report.outcome,
                               "seconds": round(report.duration, 1),
                               "recorded": datetime.date.today().isoformat()}
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1, sort_keys=True)
    os.replace(tmp, path)
