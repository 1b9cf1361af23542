#!/usr/bin/env python3
"""A plant-side driver in Python: an emulated DC motor speed loop (its own
dynamics, an encoder, a PWM stage that acts late) behind tauguard's
unchanged controller, on iceoryx2's own bindings (docs/HARDWARE.md).

    tauguard run scenarios/dc-motor-python.toml --mode lockstep

It only reads commands and publishes: states on `state`, and one
IntervalReport per command on `feed` when its interval closes. It writes no
records and judges nothing: tauguard's observer, in the launcher, measures
every command on this driver's clock and gives the verdict.

The motor: J w' = Kt (V - Ke w)/R - b w - T_load(t), x = w - w_ref, the
command u = V - V_nom, integrated by Euler at the scenario's h.
"""

import math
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
INF = float("inf")


class Motor:
    """The motor, its encoder and its PWM stage, one tick at a time."""

    def __init__(self, p: dict, h: float, x0: float):
        self.p, self.h = p, h
        self.w = p["w_ref"] + x0
        self.tick = 0
        self.v_nom = (p["b"] * p["r"] / p["kt"] + p["ke"]) * p["w_ref"]
        self.v = self.v_nom
        self.pending = None
        self.enc_period = max(1, round(p["encoder_period_us"] * 1e-6 / h))
        self.latency = round(p["pwm_latency_us"] * 1e-6 / h)
        self.encoder = (0, self.quantize(self.w))

    def quantize(self, v):
        q = self.p["encoder_resolution"]
        return round(v / q) * q

    def sigma(self):
        return self.w - self.p["w_ref"]

    def command(self, u: float) -> int:
        """The voltage of `u` acts `latency` ticks from now: its effect tick."""
        v = min(max(self.v_nom + u, -self.p["v_max"]), self.p["v_max"])
        at = self.tick + self.latency
        self.pending = (at, v)
        return at

    def step(self):
        p = self.p
        if self.pending is not None and self.tick >= self.pending[0]:
            self.v = self.pending[1]
            self.pending = None
        t = self.tick * self.h
        load = p["load_amplitude"] * math.sin(2 * math.pi * p["load_hz"] * t)
        if t >= p["load_step_at"]:
            load += p["load_step"]
        i = (self.v - p["ke"] * self.w) / p["r"]
        self.w += self.h * ((p["kt"] * i - p["b"] * self.w - load) / p["j"])
        self.tick += 1
        if self.tick % self.enc_period == 0:
            self.encoder = (self.tick, self.quantize(self.w))


class Account:
    """The sliding variable's extremes and each set's first exit and exit
    count over some ticks."""

    def __init__(self):
        self.lo, self.hi = INF, -INF
        self.first = [w.NO_COMMAND] * 3
        self.first_sigma = [0.0] * 3
        self.exits = [0] * 3
        self.non_finite = 0


class Watch:
    """Each set's exits: a tick outside after a tick inside, once a sample
    entered it (docs/HARDWARE.md), into two accounts: since the previous
    state (the state's fields) and since the command's effect (the feed's)."""

    def __init__(self, bounds):
        self.bounds = bounds
        self.entered = [False] * len(bounds)
        self.outside = [False] * len(bounds)
        self.since, self.interval = Account(), Account()

    def on_sample(self, sigma):
        for i, b in enumerate(self.bounds):
            if not self.entered[i] and abs(sigma) < b:
                self.entered[i], self.outside[i] = True, False

    def observe(self, n, sigma):
        for acc in (self.since, self.interval):
            if sigma < acc.lo:
                acc.lo = sigma
            if sigma > acc.hi:
                acc.hi = sigma
        a = abs(sigma)
        if not math.isfinite(a):
            self.since.non_finite += 1
            self.interval.non_finite += 1
        for i, b in enumerate(self.bounds):
            out = not (a < b)
            if out != self.outside[i] and self.entered[i]:
                if out:
                    for acc in (self.since, self.interval):
                        acc.exits[i] += 1
                        if acc.first[i] == w.NO_COMMAND:
                            acc.first[i], acc.first_sigma[i] = n, sigma
                self.outside[i] = out


def main(argv) -> int:
    a = w.args_of(argv)
    scn = w.scenario(a.scenario)
    ctl, pl, drv = scn["controller"], scn["plant"], scn["driver"]
    h, tau, eps, c1 = pl["h"], ctl["tau"], ctl["eps"], ctl["c1"]
    dbar = scn.get("bounds", {}).get("dbar", 0.0)
    # The barrier, Div 3 u Div 4 and Div 4 (the paper's divisions).
    bounds = [eps, c1 / (c1 + 1.0) * eps, dbar / (1.0 + dbar) * eps]
    m = round(tau / h)
    total = round(scn["duration"] / h)
    tag = w.run_tag(a.run_id)

    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.append(True))

    node = w.node("plant")
    w.cleanup_dead_nodes(node)
    states = w.service(node, a.run_id, "state", w.PlantState).publisher_builder().create()
    commands = w.service(node, a.run_id, "command", w.ControlCommand).subscriber_builder().create()
    feed = w.service(node, a.run_id, "feed", w.IntervalReport).publisher_builder().create()

    motor = Motor(drv, h, pl["x0"])
    watch = Watch(bounds)
    t0_ns = 0
    # The command in force: (k, sample step, effect step, u, sigma sampled).
    cur = (w.NO_COMMAND, 0, 0, 0.0, motor.encoder[1] - drv["w_ref"])
    pending = []  # commands received, waiting for their effect tick
    seq = 0
    watch.on_sample(cur[4])

    def publish_state(flags=0, sample_seq=None):
        nonlocal seq
        st = w.PlantState()
        st.layout_version = w.LAYOUT_VERSION
        st.flags = flags
        st.seq = seq if sample_seq is None else sample_seq
        enc_tick, enc = motor.encoder
        st.step = enc_tick
        st.t = enc_tick * h
        st.sigma = enc - drv["w_ref"]
        st.u_applied = cur[3]
        st.u_k = cur[0]
        st.mono_ns = time.monotonic_ns()
        st.t0_ns = t0_ns
        st.u_effect_step = cur[2] if cur[0] != w.NO_COMMAND else w.NO_COMMAND
        since = watch.since
        st.sigma_min, st.sigma_max = since.lo, since.hi
        for i in range(3):
            st.first_exit[i] = since.first[i]
        st.dim = 1
        st.x[0] = st.sigma
        w.publish(states, st)
        watch.since = Account()
        seq += 1

    def close(end_step, flags=0):
        """The interval of the command in force ends at `end_step`."""
        r = w.IntervalReport()
        r.layout_version = w.LAYOUT_VERSION
        r.flags = flags
        r.k, r.sample_step, r.effect_step, r.u, r.sigma_sampled = cur
        r.end_step = end_step
        acc = watch.interval
        r.sigma_min, r.sigma_max = acc.lo, acc.hi
        for i in range(3):
            r.first_exit[i] = acc.first[i]
            r.exit_sigma[i] = acc.first_sigma[i]
            r.exits[i] = acc.exits[i]
        r.non_finite = acc.non_finite
        r.run_tag = tag
        r.sigma_end = motor.sigma()
        w.publish(feed, r)
        watch.interval = Account()

    def take(c):
        """A command of this run: its voltage acts after the PWM stage."""
        if c.run_tag != tag or c.flags & w.CMD_FINAL:
            return
        pending.append((motor.command(c.u), c))

    def advance_to(n):
        """Integrate to tick `n`, switching commands at their effect ticks."""
        nonlocal cur
        while motor.tick < n:
            while pending and pending[0][0] <= motor.tick:
                at, c = pending.pop(0)
                close(at)
                cur = (c.k, c.state_step, at, c.u, c.sigma_sampled)
                watch.on_sample(c.sigma_sampled)
            motor.step()
            watch.observe(motor.tick, motor.sigma())

    def finish(flags) -> None:
        close(motor.tick, w.FEED_CUT)
        publish_state(w.STATE_FINAL | flags)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            c = w.receive(commands)
            if c is not None and c.flags & w.CMD_FINAL:
                return
            time.sleep(0.001)

    if a.mode == "lockstep":
        for k in range(math.ceil(total / m)):
            publish_state(sample_seq=k)
            end = time.monotonic() + a.peer_timeout
            got = None
            while got is None:
                if stop:
                    finish(w.STATE_STOP)
                    return EXIT_INTERRUPTED
                c = w.receive(commands)
                if c is None:
                    if time.monotonic() > end:
                        print(f"motor_driver.py: no command {k} within {a.peer_timeout} s", file=sys.stderr)
                        return EXIT_PEER_TIMEOUT
                    time.sleep(0)
                elif c.layout_version != w.LAYOUT_VERSION:
                    print(f"peer sent layout version {c.layout_version}, this side speaks 2: refusing", file=sys.stderr)
                    return EXIT_PROTOCOL
                elif c.run_tag == tag and c.k == k and not c.flags & w.CMD_FINAL:
                    got = c
                elif c.flags & w.CMD_FINAL and c.flags & w.CMD_STOP:
                    finish(w.STATE_STOP)
                    return EXIT_INTERRUPTED
            take(got)
            advance_to(min((k + 1) * m, total))
        finish(0)
        return EXIT_OK

    # Realtime: tick n is due at t0 + n h; catch up with the clock, take
    # every command that arrived, publish the newest state.
    t0_ns = time.monotonic_ns() + 50_000_000
    publish_state()
    h_ns = h * 1e9
    last_published = 0
    while motor.tick < total:
        if stop:
            finish(w.STATE_STOP)
            return EXIT_INTERRUPTED
        now = time.monotonic_ns()
        due = min(total, max(0, int((now - t0_ns) / h_ns)))
        advance_to(due)
        # A command acts from the tick it was read at, after the PWM stage.
        while True:
            c = w.receive(commands)
            if c is None:
                break
            if c.layout_version != w.LAYOUT_VERSION:
                print(f"peer sent layout version {c.layout_version}, this side speaks 2: refusing", file=sys.stderr)
                return EXIT_PROTOCOL
            if c.flags & w.CMD_FINAL and c.flags & w.CMD_STOP:
                finish(w.STATE_STOP)
                return EXIT_INTERRUPTED
            take(c)
        if motor.tick > last_published:
            last_published = motor.tick
            publish_state()
    finish(0)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
