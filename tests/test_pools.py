"""The local process pools' stop (sweep._stop_pool, postflutter.run_many) and the exceptions that
cross them."""

from __future__ import annotations

import multiprocessing
import pickle
import signal
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest
from aeroharvest import postflutter as pf
from aeroharvest.case import CaseError
from aeroharvest.flutter_time import TimeRunError
from aeroharvest.hamming import ConvergenceError
from aeroharvest.simulate import RunTerminated, SimulationError
from aeroharvest.sweep import SweepTerminated, _stop_pool
from interrupts import deaf_and_idle, terminate_self_at


@pytest.mark.parametrize("err", [
    RunTerminated(15, "/x/run.checkpoint.nc"), SweepTerminated(1), CaseError("case.toml", "speed", "must be > 0"),
    TimeRunError("no growth", 8.5, "decay", 2.0), ConvergenceError(7, 1e-6, 20, 1e-10),
    SimulationError("touch", None, physical=False),
], ids=lambda e: type(e).__name__)
def test_the_packages_exceptions_cross_a_process_pool_unchanged(err):
    """Pickled as a pool sends a worker's exception back: the same class, message, status and fields
    (RunTerminated had failed to unpickle, which broke the pool; SweepTerminated came back as 271)."""
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and back.args == err.args and str(back) == str(err)
    assert vars(back) == vars(err)
    if isinstance(err, SystemExit):
        assert back.code == err.code == 128 + err.signal


def _wait_for(*files, timeout=60.0):
    t0 = time.monotonic()
    while not all(f.exists() for f in files):  # a loaded host can take seconds to spawn and import
        assert time.monotonic() - t0 < timeout, f"{files} not made in {timeout} s"
        time.sleep(0.05)


def _exit_codes(procs, timeout=10.0):
    """The workers' exit codes, once known: the pool's own thread reaps a killed worker too, and the
    one of two waits that loses the race sees it 'alive' for a moment (1 run in 12 had failed so)."""
    t0 = time.monotonic()
    while any(p.exitcode is None for p in procs) and time.monotonic() - t0 < timeout:
        time.sleep(0.05)
    return [p.exitcode for p in procs]


def test_a_stopped_pool_kills_a_worker_that_outlives_sigterm(tmp_path):
    """A worker that takes SIGTERM and then waits without CPU (as on a dead worker's queue lock) is
    killed after it stalls, not left running after us."""
    ex = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
    ex.submit(deaf_and_idle, str(tmp_path / "ready"))
    _wait_for(tmp_path / "ready")  # its handler is in place (a fixed 2 s wait had been short under load)
    (proc,) = list(ex._processes.values())
    t0 = time.monotonic()
    _stop_pool(ex, grace_s=8.0)
    took = time.monotonic() - t0
    assert _exit_codes([proc]) == [-signal.SIGKILL]
    assert took < 6.0  # the stall (1 s of CPU standing still) ended it, not the 8 s grace


def test_a_stopped_pool_lets_a_checkpointing_worker_finish_beside_an_idle_one(tmp_path):
    """The stop SIGTERMs every worker, waits while any of them still works (the one writing its
    checkpoint, 2 s of CPU) though another stands idle, and only then kills what is left; a review's
    mutants (no SIGTERM, no grace, kill once any worker stalls) each lost the checkpoint."""
    from interrupts import checkpoint_at_signal

    ck, ready = tmp_path / "run.checkpoint", tmp_path / "idle.ready"
    ex = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"))
    busy = ex.submit(checkpoint_at_signal, (str(ck), 2.0))
    ex.submit(deaf_and_idle, str(ready))
    _wait_for(ready, tmp_path / "run.checkpoint.ready")
    procs = list(ex._processes.values())
    t0 = time.monotonic()
    _stop_pool(ex)  # its default grace, 10 s
    took = time.monotonic() - t0
    assert ck.is_file() and ck.read_text() == f"written after [{int(signal.SIGTERM)}]"
    assert busy.exception(timeout=30) is not None  # the point ended by its signal, not as a result
    assert None not in _exit_codes(procs)
    assert 2.0 <= took < 8.0  # the checkpoint's 2 s, then the idle one's 1 s stall: not the 10 s grace


def test_cpu_seconds_reads_this_process_cpu_time():
    import os

    from aeroharvest.sweep import _cpu_seconds

    before = _cpu_seconds(os.getpid())
    t0 = time.process_time()
    while time.process_time() - t0 < 0.5:
        sum(range(1000))
    after = _cpu_seconds(os.getpid())
    assert before is not None and 0.3 <= after - before <= 5.0  # clock ticks of 10 ms


def test_a_pool_worker_dies_with_its_parent():
    """_init_worker (every local pool's initializer) asks Linux for SIGKILL when the parent dies."""
    import subprocess
    import sys

    code = ("import ctypes; from aeroharvest.sweep import _init_worker; _init_worker(1); "
            "v = ctypes.c_int(); ctypes.CDLL(None).prctl(2, ctypes.byref(v)); print(v.value)")  # PR_GET_PDEATHSIG
    out = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and int(out.stdout) == int(signal.SIGKILL), out.stderr


def test_run_many_stops_at_sigterm_and_cancels_the_points_not_started():
    """SIGTERM while run_many waits is a SweepTerminated (status 143) once it next checks, and the
    points not yet started never run."""
    ran = []

    def point(p):
        ran.append(p)
        return terminate_self_at(p)

    with ThreadPoolExecutor(2) as ex, pytest.raises(SweepTerminated) as info:
        pf.run_many(point, range(200), executor=ex, progress=False)
    assert info.value.code == 143 and info.value.signal == signal.SIGTERM
    assert len(ran) < 50  # the rest were cancelled (4 ran: a signal is seen within 0.25 s)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is restored


def test_run_many_turns_a_workers_own_stop_after_a_signal_into_sweep_terminated(monkeypatch):
    """A SIGTERM that reached a worker too can surface first as that worker's RunTerminated (or a
    broken pool) before run_many's own check sees it: still SweepTerminated, status 143 (the check is
    disabled here to reach that order every time; a review's mutant that re-raised as is had passed)."""
    import os

    from aeroharvest import sweep

    def point(p):
        if p == 0:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.3)  # the main thread's handler records it
            raise RunTerminated(signal.SIGTERM, "/x/run.checkpoint.nc")
        time.sleep(0.05)
        return p

    monkeypatch.setattr(sweep, "_check_terminated", lambda asked: None)
    with ThreadPoolExecutor(1) as ex, pytest.raises(SweepTerminated) as info:
        pf.run_many(point, range(5), executor=ex, progress=False)
    assert info.value.code == 143 and isinstance(info.value.__cause__, RunTerminated)


def test_run_many_passes_a_failure_on_and_cancels_the_rest():
    calls = []

    def fail_at_2(p):
        calls.append(p)
        time.sleep(0.02)
        if p == 2:
            raise ZeroDivisionError("point 2")
        return p

    with ThreadPoolExecutor(1) as ex, pytest.raises(ZeroDivisionError, match="point 2"):
        pf.run_many(fail_at_2, range(100), executor=ex, progress=False)
    assert len(calls) < 10


_STOPPED_POOL_SCRIPT = """
import multiprocessing, sys, time
from concurrent.futures import ProcessPoolExecutor
sys.path.insert(0, {tests!r})
from aeroharvest.sweep import _init_worker, _stop_pool
from interrupts import bar_then_sleep
if __name__ == "__main__":
    ex = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker, initargs=(1,))
    futures = [ex.submit(bar_then_sleep) for _ in range(2)]
    time.sleep(3.0)
    _stop_pool(ex)
    print("stopped", [f.done() for f in futures])
"""


def test_a_stopped_pool_leaves_no_leaked_semaphores_behind(tmp_path):
    """Workers killed by the pool's stop had each left tqdm's multiprocessing lock behind, and the
    resource tracker warned of 'leaked semaphore objects' after every Ctrl-C of a reproduction."""
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "stop.py"
    script.write_text(_STOPPED_POOL_SCRIPT.format(tests=str(Path(__file__).parent)))
    done = subprocess.run([sys.executable, str(script)], check=False, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "stopped" in done.stdout, done.stderr
    assert "leaked" not in done.stderr, done.stderr


_GROUP_SIGNAL_SCRIPT = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal's program (pytest's may ignore it)
sys.path.insert(0, {tests!r})
from aeroharvest import postflutter as pf
from interrupts import checkpoint_at_signal
if __name__ == "__main__":
    # two workers; the signal reaches the whole group
    pf.run_many(checkpoint_at_signal, {points!r}, workers=2, progress=False)
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signal_to_the_whole_group_lets_the_run_in_flight_finish_its_checkpoint(tmp_path, sig):
    """Ctrl-C (or a group's SIGTERM) reaches every worker: an idle one had died of it, the standard
    pool then SIGTERMed the others, and that second signal cut the run's checkpoint short."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    ck = tmp_path / "run.checkpoint"
    script = tmp_path / "group.py"
    script.write_text(_GROUP_SIGNAL_SCRIPT.format(tests=str(Path(__file__).parent), points=[str(ck), None]))
    proc = subprocess.Popen([sys.executable, str(script)], start_new_session=True, stderr=subprocess.PIPE, text=True)
    _wait_for(tmp_path / "run.checkpoint.ready")  # a worker runs the point, its handlers in place
    time.sleep(2.0)  # the other worker, spawned with it, idles (the point None returned at once)
    assert proc.poll() is None
    t_sig = time.monotonic()
    os.killpg(proc.pid, getattr(signal, sig))
    err = proc.communicate(timeout=60)[1]
    took = time.monotonic() - t_sig
    assert proc.returncode != 0
    assert ck.is_file() and ck.read_text().startswith("written"), err
    assert took < 8.0, took  # the 1.5 s checkpoint, not the whole 10 s grace (a review's mutant waited it out)
    assert "cut short" not in err and "leaked" not in err, err
    t0 = time.monotonic()
    while (left := subprocess.run(["pgrep", "-a", "-g", str(proc.pid)], check=False, capture_output=True, text=True).stdout) \
            and time.monotonic() - t0 < 5.0:  # the resource tracker ends a moment after its last user
        time.sleep(0.1)
    assert left == ""  # no worker outlives the stop


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_the_grace_waits_for_every_run_in_flight_not_for_the_queued_points(tmp_path, sig):
    """Two runs in flight, one slow to checkpoint, and points queued behind them: the queued point
    that the stop ends at once (_PoolStopped) had counted as a run ended, the wait stopped at the
    quick run, and the pool's stop signalled the slow one a second time, cutting its checkpoint."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    quick, slow = tmp_path / "quick.checkpoint", tmp_path / "slow.checkpoint"
    queued = [(str(tmp_path / f"q{i}.checkpoint"), 0.2) for i in range(3)]
    script = tmp_path / "grace.py"
    script.write_text(_GROUP_SIGNAL_SCRIPT.format(tests=str(Path(__file__).parent),
                                                  points=[(str(quick), 0.01), (str(slow), 3.0)] + queued))
    proc = subprocess.Popen([sys.executable, str(script)], start_new_session=True, stderr=subprocess.PIPE, text=True)
    _wait_for(tmp_path / "quick.checkpoint.ready", tmp_path / "slow.checkpoint.ready")  # both in flight
    assert proc.poll() is None
    os.killpg(proc.pid, getattr(signal, sig))
    err = proc.communicate(timeout=60)[1]
    assert quick.is_file() and slow.is_file(), err
    assert "cut short" not in err, err
    assert not any(Path(q).exists() for q, _ in queued), (err, [Path(q).read_text() for q, _ in queued if Path(q).exists()])  # the queued points never started
