"""Shared test configuration.

- matplotlib draws off-screen (Agg).
- hypothesis: no per-example deadline (the machine is shared and noisy). Two profiles:

  ``ci`` (selected when ``CI=true``): derandomised, so a CI run draws the same examples every
  time and a landing never depends on luck; no example database (nothing to carry over).
  ``default`` (local runs): randomised, failures saved in ``.hypothesis/`` and replayed first
  on the next run; the failing example is printed with a ``@reproduce_failure`` blob.

  Replay a failure: a CI failure replays exactly with ``CI=true pytest tests/test_x.py::test_y``;
  a local one is replayed by re-running the test (the database), or by pasting the printed
  ``@reproduce_failure(...)`` decorator; ``pytest --hypothesis-seed=N`` pins a local run.
- Under pytest-xdist (``make test``'s first phase: ``-n 2 --dist loadgroup``) a module's tests
  run on one worker, so its module fixtures (a server, a browser) are set up once. The
  ``realtime`` modules run in a second phase on three workers test by test (``--dist load``:
  they have no module fixtures, and their time is mostly waiting on an emulated robot's
  clock), except the ``strict_timing`` tests (the UR watchdog at UR's own rule), which run in
  a third alone; the ``browser`` modules in a fourth, serially.
- SIGINT is delivered as usual even when the suite was started as a shell's background job
  (which starts with SIGINT ignored and would pass that on to every child): the tests that
  stop ``teachapp serve`` with Ctrl-C's signal need it.
"""

from __future__ import annotations

import os
import signal

os.environ.setdefault("MPLBACKEND", "Agg")
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    # A handler (unlike SIG_IGN) is reset to the default at exec: children get SIGINT back.
    signal.signal(signal.SIGINT, signal.default_int_handler)

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "default",
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "ci",
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
PROFILE = "ci" if os.environ.get("CI") == "true" else "default"
settings.load_profile(PROFILE)


def pytest_report_header(config: pytest.Config) -> str:
    """Say which hypothesis profile runs, and how to replay a failure."""
    seed = config.getoption("hypothesis_seed", default=None)
    if PROFILE == "ci":
        how = "derandomised (CI=true replays the same examples)"
    elif seed is not None:
        how = f"seed {seed} (--hypothesis-seed)"
    else:
        how = "randomised; failures are saved in .hypothesis/ and replayed on the next run"
    return f"hypothesis profile {PROFILE!r}: {how}"


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test without an ``xdist_group`` mark is grouped with its module (module docstring)."""
    for item in items:
        module = getattr(item, "module", None)  # a Python test's module (not every item has one)
        if item.get_closest_marker("xdist_group") is None and module is not None:
            item.add_marker(pytest.mark.xdist_group(module.__name__))
