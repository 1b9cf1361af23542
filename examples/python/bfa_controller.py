#!/usr/bin/env python3
"""The paper's laws (BFA, BFSAT, linear saturated) as a tauguard controller
process in Python, on iceoryx2's own bindings: a complete example of a
controller written outside tauguard (docs/CONTROLLER.md).

    pip install ./python    # tauguard_wire, with iceoryx2==0.10.0
    tauguard run samg1 --controller-command "python3 examples/python/bfa_controller.py"

Copy this file anywhere to start your own law (`law_of` is the part to
replace): with the package installed, it runs from any folder.

The plant side measures every command's timing on its own clock and
tauguard judges the run; this program only reads states and answers them.
"""

import os
import signal
import sys
import time

try:
    import tauguard_wire as w
except ModuleNotFoundError as e:
    # Not installed (`pip install ./python`, which any folder can import
    # from): when this file runs from its place in a clone, the package is
    # ../../python, so the examples work without installing. A copy
    # elsewhere needs the install.
    if e.name != "tauguard_wire":
        raise
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path.insert(0, os.path.join(here, "..", "..", "python"))
    try:
        import tauguard_wire as w
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            "No module named 'tauguard_wire': install it with "
            "`pip install ./python` from a tauguard clone",
            name="tauguard_wire",
        ) from None

EXIT_OK, EXIT_PEER_TIMEOUT, EXIT_PROTOCOL, EXIT_INTERRUPTED = 0, 4, 6, 130


def law_of(ctl: dict):
    """u(sigma) of the scenario's law, with the Rust side's arithmetic
    (core/src/control.rs), so that lockstep is bit-identical."""
    kind = ctl["law"]
    eps = ctl.get("eps")

    def bfa(x):
        floor = eps * 2.220446049250313e-16  # f64::EPSILON
        den = eps - abs(x)
        den = max(den, floor) if den >= 0.0 else min(den, -floor)
        return -x / den

    if kind == "bfa":
        return bfa
    c1 = ctl["c1"]
    if kind == "bfsat":

        def bfsat(x):
            if abs(x) >= c1 / (c1 + 1.0) * eps:
                return -c1 * (1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0)
            return bfa(x)

        return bfsat
    if kind == "linear":
        k = ctl["k"]
        return lambda x: max(-c1, min(c1, -k * x))
    raise SystemExit(f"controller.law = {kind!r}: this example knows bfa, bfsat, linear")


def main(argv) -> int:
    a = w.args_of(argv)
    scn = w.scenario(a.scenario)
    ctl = scn["controller"]
    u_of = law_of(ctl)
    safe = scn["plant"].get("safe_command", 0.0)
    tau = ctl["tau"]
    tag = w.run_tag(a.run_id)
    deadline_actuation = scn["plant"].get("actuation", {}).get("at") == "deadline"

    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.append(True))

    node = w.node("controller")
    w.cleanup_dead_nodes(node)
    commands = w.service(node, a.run_id, "command", w.ControlCommand).publisher_builder().create()
    states = w.service(node, a.run_id, "state", w.PlantState).subscriber_builder().create()

    def answer(k, st, wake_ns):
        c = w.ControlCommand()
        c.layout_version = w.LAYOUT_VERSION
        c.k = k
        sigma = st.sigma
        c.u = u_of(sigma) if sigma == sigma and abs(sigma) != float("inf") else safe
        c.state_seq = st.seq
        c.state_step = st.step
        c.sigma_sampled = sigma
        c.wake_ns = wake_ns
        c.publish_ns = time.monotonic_ns()
        c.run_tag = tag
        w.publish(commands, c)

    def final(flags):
        c = w.ControlCommand()
        c.layout_version = w.LAYOUT_VERSION
        c.flags = flags
        c.run_tag = tag
        w.publish(commands, c)

    def next_state(timeout):
        """The next state, or None after `timeout` seconds of silence."""
        end = time.monotonic() + timeout
        while not stop:
            st = w.receive(states)
            if st is not None:
                if st.layout_version != w.LAYOUT_VERSION:
                    raise SystemExit(
                        f"peer sent layout version {st.layout_version}, this side speaks {w.LAYOUT_VERSION}"
                    )
                return st
            if time.monotonic() > end:
                return None
            time.sleep(0)
        return None

    first_timeout = a.connect_timeout if a.connect_timeout is not None else 10.0
    expect = 0
    last_sample = None
    timeout = first_timeout
    while True:
        st = next_state(timeout)
        if stop:
            final(w.CMD_FINAL | w.CMD_STOP)
            return EXIT_INTERRUPTED
        if st is None:
            print(f"bfa_controller.py: no state within {timeout} s", file=sys.stderr)
            return EXIT_PEER_TIMEOUT
        timeout = a.peer_timeout
        if st.flags & w.STATE_FINAL:
            final(w.CMD_FINAL)
            return EXIT_INTERRUPTED if st.flags & w.STATE_STOP else EXIT_OK
        now = time.monotonic_ns()
        if a.mode == "lockstep":
            if st.seq != expect:
                print(f"lockstep sample gap: expected k = {expect}, received k = {st.seq}", file=sys.stderr)
                return EXIT_PROTOCOL
            answer(st.seq, st, now)
            expect += 1
        elif deadline_actuation:
            # The plant latches its samples: answer each new one, k = seq.
            if st.flags & w.STATE_SAMPLE and st.seq != last_sample:
                last_sample = st.seq
                answer(st.seq, st, now)
        else:
            # Wake at t0 + k tau: answer the newest state with k, the
            # deadline index.
            k = max(0, int((now - st.t0_ns) // int(tau * 1e9))) if st.t0_ns else 0
            if k != last_sample:
                last_sample = k
                answer(k, st, now)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
