"""tauguard's wire (layout version 2) for Python, on iceoryx2's own bindings.

The three payloads as ctypes structures whose type names, sizes and
alignments are the Rust side's (runtime/src/transport/msg.rs), and the
services opened with the settings both sides share (docs/HARDWARE.md,
"Services"). A test checks the sizes and offsets against the Rust layout.
"""

import ctypes
import os

import iceoryx2 as iox2

LAYOUT_VERSION = 2
MAX_DIM = 8

STATE_FINAL = 1
STATE_SAFE = 2
STATE_STOP = 4
STATE_SAMPLE = 8
# A rehearsal before step 0 (realtime): take nothing from it.
STATE_WARMUP = 16
CMD_FINAL = 1
CMD_STOP = 2
# A warm-up before step 0 (realtime, run tag 0): take nothing from it.
CMD_WARMUP = 4
FEED_CUT = 1
FEED_SAFE = 2
NO_COMMAND = 2**64 - 1

# The settings of every service of a run (runtime/src/transport/mod.rs).
STATE_BUFFER = 1
COMMAND_BUFFER = 4096


class PlantState(ctypes.Structure):
    """What the plant side publishes (192 bytes)."""

    _fields_ = [
        ("layout_version", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("seq", ctypes.c_uint64),
        ("step", ctypes.c_uint64),
        ("t", ctypes.c_double),
        ("sigma", ctypes.c_double),
        ("u_applied", ctypes.c_double),
        ("u_k", ctypes.c_uint64),
        ("mono_ns", ctypes.c_uint64),
        ("t0_ns", ctypes.c_uint64),
        ("u_effect_step", ctypes.c_uint64),
        ("sigma_min", ctypes.c_double),
        ("sigma_max", ctypes.c_double),
        ("first_exit", ctypes.c_uint64 * 3),
        ("dim", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("x", ctypes.c_double * MAX_DIM),
    ]

    @staticmethod
    def type_name() -> str:
        return "tauguard::PlantState"


class ControlCommand(ctypes.Structure):
    """What the controller side publishes (72 bytes)."""

    _fields_ = [
        ("layout_version", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("k", ctypes.c_uint64),
        ("u", ctypes.c_double),
        ("state_seq", ctypes.c_uint64),
        ("state_step", ctypes.c_uint64),
        ("sigma_sampled", ctypes.c_double),
        ("wake_ns", ctypes.c_uint64),
        ("publish_ns", ctypes.c_uint64),
        ("run_tag", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "tauguard::ControlCommand"


class IntervalReport(ctypes.Structure):
    """What the plant side publishes on the feed when a command's interval
    closes (152 bytes): what tauguard's observer judges the run from."""

    _fields_ = [
        ("layout_version", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("k", ctypes.c_uint64),
        ("sample_step", ctypes.c_uint64),
        ("effect_step", ctypes.c_uint64),
        ("end_step", ctypes.c_uint64),
        ("sigma_sampled", ctypes.c_double),
        ("sigma_min", ctypes.c_double),
        ("sigma_max", ctypes.c_double),
        ("first_exit", ctypes.c_uint64 * 3),
        ("exit_sigma", ctypes.c_double * 3),
        ("exits", ctypes.c_uint32 * 3),
        ("non_finite", ctypes.c_uint32),
        ("u", ctypes.c_double),
        ("run_tag", ctypes.c_uint64),
        ("sigma_end", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        return "tauguard::IntervalReport"


def run_tag(run_id: str) -> int:
    """FNV-1a (64 bit) of the run id: carried by every command and report."""
    h = 0xCBF29CE484222325
    for b in run_id.encode():
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def node(role: str):
    """A node of this process (the domain variables of docs/HARDWARE.md are
    honoured by tauguard's side; the default config is shared)."""
    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    name = iox2.NodeName.new(f"tauguard-{role}")
    return (
        iox2.NodeBuilder.new()
        .name(name)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )


def service(n, run_id: str, channel: str, payload):
    """Open (or create) one of the run's services with the shared settings."""
    name = iox2.ServiceName.new(f"tauguard/{run_id}/{channel}")
    return (
        n.service_builder(name)
        .publish_subscribe(payload)
        .history_size(1)
        .subscriber_max_buffer_size(STATE_BUFFER if channel == "state" else COMMAND_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .max_publishers(1)
        .max_subscribers(4)
        .max_nodes(8)
        .enable_safe_overflow(True)
        .open_or_create()
    )


def cleanup_dead_nodes(n) -> None:
    """Remove what killed processes left behind (as tauguard's sides do)."""
    n.try_cleanup_dead_nodes()


def publish(publisher, value) -> None:
    """Send one payload."""
    sample = publisher.loan_uninit()
    sample = sample.write_payload(value)
    sample.send()


def receive(subscriber):
    """The next payload (a copy), or None."""
    sample = subscriber.receive()
    if sample is None:
        return None
    p = sample.payload().contents
    out = type(p).from_buffer_copy(p)
    del sample
    return out


def args_of(argv):
    """tauguard's process arguments (docs/CONTROLLER.md)."""
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--mode", choices=["lockstep", "realtime"], required=True)
    ap.add_argument("--peer-timeout", type=float, default=2.0)
    ap.add_argument("--connect-timeout", type=float, default=None)
    return ap.parse_args(argv)


def scenario(path: str) -> dict:
    """The scenario the launcher wrote (TOML)."""
    import tomllib

    with open(path, "rb") as f:
        return tomllib.load(f)


def out_file(out: str, name: str) -> str:
    return os.path.join(out, name)
