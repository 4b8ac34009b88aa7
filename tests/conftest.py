"""Shared test fixtures: small datasets in the real RadarScenes format, made once per session.

* ``radarscenes_dataset(categories=None, **kwargs)``: a hand-made dataset of
  :func:`fixtures_radarscenes.write_fixture_dataset` (``kwargs`` go to ``make_sequence``).
* ``simulated_dataset(sequences, duration, seed)``: a dataset written by the simulator.
* ``simulated_nuscenes(scenes, duration, seed)``: a nuScenes dataroot (v1.0-mini) written by
  the simulator.
* ``tiny`` (per module): the CLI tests' fixture dataset, cache and tiny config
  (:func:`fixtures_cli.write_tiny`); ``cli_env``: one torch thread and no inherited run
  folder, for tests that run the CLI in-process.

Both are factories: the same arguments return the same folder, written on first use. The
folders are shared between test files, so a test must not modify them; a test that
corrupts or rewrites files writes its own copy under ``tmp_path``.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from fixtures_cli import write_tiny
from fixtures_radarscenes import write_fixture_dataset
from radar_pyg.sim import simulate_radarscenes


def _memoized(tmp_path_factory, prefix: str, write):
    made: dict = {}

    def make(*args, **kwargs) -> Path:
        key = repr((args, sorted(kwargs.items())))
        if key not in made:
            made[key] = write(tmp_path_factory.mktemp(prefix), *args, **kwargs)
        return made[key]

    return make


@pytest.fixture(scope="session")
def radarscenes_dataset(tmp_path_factory):
    """Factory ``(categories=None, **make_sequence_kwargs) -> root`` of shared fixture datasets."""
    return _memoized(
        tmp_path_factory,
        "radarscenes",
        lambda base, categories=None, **kw: write_fixture_dataset(base / "RadarScenes", categories, **kw),
    )


@pytest.fixture(scope="session")
def simulated_dataset(tmp_path_factory):
    """Factory ``(sequences, duration, seed) -> root`` of shared simulated datasets."""
    return _memoized(
        tmp_path_factory,
        "simulated",
        lambda base, sequences, duration, seed: simulate_radarscenes(
            base / "root", sequences, duration, seed, progress=False
        ),
    )


@pytest.fixture(scope="session")
def simulated_nuscenes(tmp_path_factory):
    """Factory ``(scenes, duration, seed) -> dataroot`` of shared simulated nuScenes dataroots."""
    from radar_pyg.sim.dataset import simulate_nuscenes

    return _memoized(
        tmp_path_factory,
        "nuscenes",
        lambda base, scenes, duration, seed: simulate_nuscenes(
            base / "nuscenes", scenes, seed, duration=duration, progress=False
        ),
    )


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The CLI tests' fixture dataset, its cache, and a tiny config file (a dict of paths)."""
    return write_tiny(tmp_path_factory.mktemp("cli"))


@pytest.fixture
def cli_env(monkeypatch):
    """2 shared cores: one torch thread is many times faster than two contending ones; no
    run folder inherited from an earlier in-process run."""
    from radar_pyg.run.run_dir import RUN_DIR_ENV

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    monkeypatch.delenv(RUN_DIR_ENV, raising=False)
    yield
    torch.set_num_threads(threads)
