"""The watchdog ends a stalled process with a report, and leaves a progressing one alone."""

import signal
import subprocess
import sys
import textwrap
import time

from atsd3_jax.training.watchdog import WATCHDOG_EXIT_CODE


def _run(body: str) -> subprocess.CompletedProcess:
    code = "import time\nfrom atsd3_jax.training.watchdog import Watchdog\n" + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


def test_stall_is_reported_and_ends_the_process():
    out = _run(
        """
        with Watchdog(1.0) as wd:
            wd.beat("waiting on the device")
            time.sleep(30)
        print("not reached")
        """
    )
    assert out.returncode == WATCHDOG_EXIT_CODE
    assert "no progress" in out.stderr and "waiting on the device" in out.stderr
    assert "not reached" not in out.stdout
    assert "Thread" in out.stderr  # the stacks of every thread are dumped


def test_beats_keep_the_process_alive_and_callback_runs_on_stall():
    out = _run(
        """
        with Watchdog(1.0) as wd:
            for i in range(8):
                time.sleep(0.3)
                wd.beat(f"step {i}")
        print("finished")
        hits = []
        with Watchdog(0.5, on_timeout=lambda msg: print("callback:", msg, flush=True)):
            time.sleep(10)
        """
    )
    assert "finished" in out.stdout
    assert "callback: watchdog: no progress" in out.stdout
    assert out.returncode == WATCHDOG_EXIT_CODE


def test_disabled_watchdog_does_nothing():
    out = _run(
        """
        with Watchdog(None) as wd:
            time.sleep(0.2)
        print("ok")
        """
    )
    assert out.returncode == 0 and "ok" in out.stdout


def test_time_stopped_is_not_a_stall():
    """A run paused with SIGSTOP for longer than the limit goes on after SIGCONT: here the run waits
    (no beat, as in a long compiled call) through a 5 s stop and 1 s more, under a 3 s limit."""
    code = textwrap.dedent(
        """
        import sys
        from atsd3_jax.training.watchdog import Watchdog
        with Watchdog(3.0) as wd:
            print("started", flush=True)
            sys.stdin.readline()
            wd.beat("after the wait")
        print("finished", flush=True)
        """
    )
    process = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)  # fmt: skip
    assert process.stdout.readline().strip() == "started"
    process.send_signal(signal.SIGSTOP)
    time.sleep(5.0)
    process.send_signal(signal.SIGCONT)
    time.sleep(1.0)  # the watchdog polls while the run still waits
    out, err = process.communicate("go\n", timeout=60)
    assert process.returncode == 0, err
    assert "finished" in out and "no progress" not in err
