#!/usr/bin/env python3
"""A controller that misbehaves from sample AT on: the BFA example until
then, and then, by --fault: `crash` (SIGKILL itself), `hang` (alive, silent),
`nan` (u = NaN once), `layout` (a command of layout version 99). For
tests/external.rs: an external controller's failures must end as the
built-in one's do."""

import os
import signal
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "examples", "python"))

import bfa_controller  # noqa: E402
import tauguard_wire as w  # noqa: E402


def main(argv):
    fault = next(a.split("=", 1)[1] for a in argv if a.startswith("--fault="))
    at = int(next(a.split("=", 1)[1] for a in argv if a.startswith("--at=")))
    rest = [a for a in argv if not a.startswith(("--fault=", "--at="))]
    publish = w.publish

    def misbehaving(publisher, c):
        if isinstance(c, w.ControlCommand) and not c.flags and c.k >= at:
            if fault == "crash":
                os.kill(os.getpid(), signal.SIGKILL)
            if fault == "hang":
                while True:
                    time.sleep(1)
            if fault == "nan" and c.k == at:
                c.u = float("nan")
            if fault == "layout" and c.k == at:
                c.layout_version = 99
        publish(publisher, c)

    w.publish = misbehaving
    return bfa_controller.main(rest)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
