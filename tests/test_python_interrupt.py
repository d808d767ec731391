"""Ctrl-C: SIGINT to a Python process inside a long fmi_runner call raises KeyboardInterrupt there
within a fraction of a second (the call waits without the GIL and looks at signals every 20 ms;
the run stops at its next output point), the interpreter does not crash, and the package still
works afterwards. Isolated (`isolate=True`), SIGINT goes to the whole process group as a
terminal's Ctrl-C does: the hosts ignore it, the caller stops and frees them, none is left.
"""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytest.importorskip("fmi_runner")

SCRIPT = textwrap.dedent('''
    import sys, time
    import fmi_runner
    fmu, what = sys.argv[1], sys.argv[2]
    isolate = what.endswith("-isolated")
    def call():
        if what.startswith("simulate"):
            fmi_runner.simulate(fmu, fmi_type="ModelExchange", stop_time=1e6,
                                output_interval=0.01, start_values={"beta": 2.5},
                                isolate=isolate)
        else:
            fmi_runner.sweep({"stop_time": 1e6, "step": 0.01,
                              "instance": [{"name": "p", "fmu": fmu}]},
                             {"p.M": [1.0, 1.5, 2.0, 2.5]}, ["p.z"], workers=2,
                             isolate=isolate)
    print("calling", flush=True)
    try:
        call()
        print("returned", flush=True)
    except KeyboardInterrupt:
        print("KeyboardInterrupt", flush=True)
    # Still usable after the interrupt.
    r = fmi_runner.simulate(fmu, stop_time=0.1, output_interval=0.01)
    print("after", len(r), flush=True)
''')


def in_session(sid):
    """The processes of session `sid` (a child started with start_new_session and its hosts)."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            # After the command: state, ppid, pgrp, session, ...
            if int(fields[3]) == sid and fields[0] != "Z":
                pids.append(int(entry))
    return pids


@pytest.mark.parametrize("what", ["simulate", "sweep", "simulate-isolated", "sweep-isolated"])
def test_sigint_raises_keyboard_interrupt_quickly(what, fmu_path, tmp_path):
    script = tmp_path / "long.py"
    script.write_text(SCRIPT)
    isolated = what.endswith("-isolated")
    child = subprocess.Popen([sys.executable, str(script), fmu_path("CartPendulum"), what],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=isolated)
    try:
        assert child.stdout.readline().strip() == "calling"
        time.sleep(1.0)  # well inside the call (it would run for hours)
        assert child.poll() is None, child.stderr.read()
        if isolated:
            hosts = [p for p in in_session(child.pid) if p != child.pid]
            assert len(hosts) == (1 if what.startswith("simulate") else 2), hosts
        sent = time.monotonic()
        if isolated:
            os.killpg(child.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole group
        else:
            os.kill(child.pid, signal.SIGINT)
        line = child.stdout.readline().strip()
        elapsed = time.monotonic() - sent
        child.wait(timeout=60)
        # Read through the file objects: readline() above may hold the next lines in its buffer
        # (communicate() would read past it from the pipe).
        out, err = child.stdout.read(), child.stderr.read()
    finally:
        if child.poll() is None:
            child.kill()
    assert line == "KeyboardInterrupt", (line, err)
    # A fraction of a second on an idle machine (measured: ~0.03 s); generous for a shared one.
    assert elapsed < 2.0, f"{elapsed:.2f} s from SIGINT to KeyboardInterrupt"
    assert child.returncode == 0, err
    assert "after 11" in out, out
    assert "panicked" not in err and "Traceback" not in err, err
    if isolated:
        assert "crashed" not in err, err
        # The hosts were freed with their runs (none outlives the interpreter that started it).
        deadline = time.monotonic() + 5.0
        while in_session(child.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert in_session(child.pid) == [], "host processes left behind"
