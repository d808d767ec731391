"""The host process of an isolated FMU instance (``simulate(..., isolate=True)`` and the like).

The runner library starts this interpreter as ``python -c <fmi_runner._HOST_MAIN> PACKAGE_DIR
__host FD FOLDER INTERFACE NAME LOGGING VERBOSE`` and talks to it through shared memory; it
loads the FMU, serves its one instance (see runner::host) and exits. A PythonFMU FMU finds
libpython already loaded and initialised here. Not for direct use.
"""
import os
import signal
import sys


def main() -> None:
    """Serves the instance and ends the process with the host's exit status. The
    interpreter's finalisation is skipped (os._exit): the FMU's library stays loaded to the
    end, and a PythonFMU one holds Python objects and threads that finalising could trip on."""
    from . import _native

    # Ctrl-C in a terminal reaches the whole process group: the process that started this host
    # decides (it stops its run at the next output point and frees the instance, which ends
    # this process); a KeyboardInterrupt here would land in a PythonFMU slave's code.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    code = _native.host_serve(sys.argv[1:])
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


if __name__ == "__main__":
    main()
