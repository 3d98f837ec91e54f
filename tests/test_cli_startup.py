"""The garbage collector around a command's start-up (teachapp.cli.startup).

Oracle: the interpreter's own record of its collections (``gc.callbacks``), its freeze count and
``gc.isenabled()``, seen from a fresh interpreter that runs the command as its command line.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

_WATCH = """
import gc, json, sys
from pathlib import Path
collections = []  # (generation, start-up objects frozen yet) of each collection
gc.callbacks.append(
    lambda phase, info: phase == "start"
    and collections.append((info["generation"], gc.get_freeze_count() > 0))
)
from teachapp.cli.main import main
"""


def _run(code: str, **extra_env: str) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    env.update(PYTHONPATH=os.pathsep.join(sys.path), **extra_env)
    done = subprocess.run(
        [sys.executable, "-c", _WATCH + code], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result: dict[str, object] = json.loads(done.stdout.splitlines()[-1])
    return result


def test_simulate_starts_without_collections_and_collects_during_its_run(tmp_path: Path) -> None:
    """`teachapp simulate` as the process's command line: no collection before its set-up is
    done, collections again during the run (its start-up objects frozen), the collector on at
    the end, the recording written."""
    out = tmp_path / "pull.mcap"
    result = _run(
        f"sys.argv = ['teachapp', 'simulate', 'straight-pull', '--out', {str(out)!r}]\n"
        "collections.clear()  # those of importing the CLI module, before main() runs\n"
        "rc = main()\n"
        "print(json.dumps({'rc': rc, 'collections': collections, 'enabled': gc.isenabled()}))\n"
    )
    assert result["rc"] == 0
    collections = result["collections"]
    assert isinstance(collections, list) and collections, "the run collected nothing"
    assert all(frozen for _, frozen in collections), "a collection ran during the start-up"
    assert result["enabled"] is True
    assert out.is_file()


def test_failed_start_up_turns_the_collector_on_and_a_callers_collector_is_left_alone() -> None:
    """An unknown scenario (exit code 2 before any run) leaves the collector on and nothing
    frozen; called with argv (from another program) the command never pauses the collector."""
    result = _run(
        "rc_caller = main(['simulate', 'no-such-scenario'])\n"
        "by_caller = list(collections)\n"
        "sys.argv = ['teachapp', 'simulate', 'no-such-scenario']\n"
        "rc_program = main()\n"
        "print(json.dumps({'rc': [rc_caller, rc_program], 'by_caller': by_caller,\n"
        "                  'enabled': gc.isenabled(), 'frozen': gc.get_freeze_count()}))\n"
    )
    assert result["rc"] == [2, 2]
    by_caller = result["by_caller"]
    assert isinstance(by_caller, list) and by_caller, "the caller's collector did not run"
    assert result["enabled"] is True
    assert result["frozen"] == 0


def test_numpy_runs_one_blas_thread_unless_the_user_set_it() -> None:
    """After a command has loaded numpy (here `simulate` refusing an unknown scenario) the
    process has one thread, numpy's OpenBLAS none of its own; a user's OPENBLAS_NUM_THREADS
    wins (two threads: the main thread and OpenBLAS's worker)."""
    code = (
        "import os\n"
        "rc = main(['simulate', 'no-such-scenario'])\n"
        "print(json.dumps({'rc': rc, 'numpy': 'numpy' in sys.modules,\n"
        "                  'threads': len(os.listdir('/proc/self/task'))}))\n"
    )
    ours = _run(code)
    assert ours == {"rc": 2, "numpy": True, "threads": 1}
    users = _run(code, OPENBLAS_NUM_THREADS="2")
    assert users == {"rc": 2, "numpy": True, "threads": 2}
