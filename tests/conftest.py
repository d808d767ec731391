"""Shared fixtures of the end-to-end tests.

`tests/run.sh` builds the workspace (debug) and packages the FMUs into target/fmus before pytest
runs; these fixtures only locate what it made and fail clearly when it is missing.
"""
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
FMUS = TARGET / "fmus"


def _registered_models():
    """The models of the FMU crate's registry (fmu::MODELS), as package-fmus lists them in
    target/fmus/models.txt. Missing, a placeholder name makes every test over the models fail
    at `fmu_path` with the command to run, rather than the tests silently not running."""
    listing = FMUS / "models.txt"
    if not listing.is_file():
        return ["models.txt-missing-run-package-fmus"]
    return [line.strip() for line in listing.read_text().splitlines() if line.strip()]


MODELS = _registered_models()


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def fmu_path():
    """fmu_path("CartPendulum") -> target/fmus/CartPendulum.fmu (must exist)."""
    def get(model):
        path = FMUS / f"{model}.fmu"
        if not path.is_file():
            pytest.fail(f"{path} is missing: run `cargo run -p fmu --bin package-fmus` first")
        return str(path)
    return get


@pytest.fixture(scope="session")
def runner_bin():
    """Path of the runner binary built by `cargo build` (debug profile)."""
    path = TARGET / "debug" / "runner"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run `cargo build -p runner` first")
    return str(path)


@pytest.fixture(scope="session")
def fmu_cache(tmp_path_factory):
    """The runner's cache of extracted FMUs for this test session (not the user's ~/.cache)."""
    return tmp_path_factory.mktemp("fmu-cache")


@pytest.fixture
def run_runner(runner_bin, fmu_cache):
    """run_runner(*args, env=None) -> CompletedProcess with text stdout/stderr (never raises on
    failure). The runner keeps extracted FMUs in the session's cache unless `env` says else."""
    def run(*args, cwd=ROOT, timeout=600, env=None):
        environment = dict(os.environ, RUNNER_FMU_CACHE=str(fmu_cache))
        environment.update(env or {})
        return subprocess.run([runner_bin, *map(str, args)], cwd=cwd, capture_output=True,
                              text=True, timeout=timeout, env=environment)
    return run
