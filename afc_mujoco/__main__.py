"""The program: ``afc-mujoco`` and ``python -m afc_mujoco`` (the same command line).

Ctrl-C and SIGTERM are taken from this module's first statement on -- before the command line
module and what it needs are imported -- so an interrupt at any moment after the interpreter has
started exits 130 with one line and no traceback (:mod:`afc_mujoco.cli` takes over once it runs).
Before this module runs, only Python's own start-up (a few tens of ms) has the default handlers.
"""

import os
import signal
import sys


def _interrupted() -> int:
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    print("interrupted: the output folder is as it was, no temporary file left", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(130)


def main() -> int:
    """Run the command line of ``sys.argv``; an interrupt while it loads exits 130."""
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        return _interrupted()
    return cli_main()


def _early(signum, frame):
    if os.getpid() != _PROGRAM:
        # A process that inherited this module (a forkserver's preload of ``__main__``, a pool
        # worker): the default, so that it ends quietly when its pool ends it.
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    raise KeyboardInterrupt


_PROGRAM = os.getpid()


try:
    signal.signal(signal.SIGINT, _early)
    signal.signal(signal.SIGTERM, _early)
except ValueError:   # imported from another thread than the main one: not the program
    pass

if __name__ == "__main__":
    sys.exit(main())
