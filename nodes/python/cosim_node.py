"""The cosim node protocol in Python, over the iceoryx2 Python bindings (exactly 0.10.0, the
release the Rust side is built with: processes of different iceoryx2 versions cannot talk).

A template for an external code that takes a node's place (docs/ports.md is the contract):
`serve(node, make_model)` opens the ports the model describes, publishes its model description,
then answers the coordinator's commands (Initialise, Step with its iterations, Converge,
Checkpoint, Stop) one report each, checking that every input message belongs to the run and
follows the previous one. The model is any object with the methods of `Model` below; the
numerics live there, the protocol here.

Element layouts are ctypes structures with the type names the Rust side registers
(`cosim.Vec3`, `cosim.Marker`, `cosim.Header`, ...). Slices are read through the element count
of our own header (`Header.count`), never `Slice.len()`, which in iceoryx2 0.10's Python
bindings counts bytes, not elements (iceoryx2 issue 1533).
"""

import argparse
import ctypes
import json
import os
import signal
import sys
import time
import tomllib

import importlib.metadata

import numpy as np

import iceoryx2 as iox2

# The iceoryx2 the Rust side is built with (Cargo.toml pins it): another release, patch level
# included, cannot talk to it.
ICEORYX2 = "0.10.0"
if importlib.metadata.version("iceoryx2") != ICEORYX2:
    raise SystemExit(f"iceoryx2 {importlib.metadata.version('iceoryx2')} is installed; the "
                     f"cosim nodes speak iceoryx2 {ICEORYX2} exactly: "
                     f"pip install iceoryx2=={ICEORYX2}")

REPORT_VALUES = 32
REPORT_MESSAGE = 240
RESTORE = 1
ITERATIVE = 1 << 31
# Command kinds and fault codes (docs/ports.md).
INITIALISE, STEP, STOP, CHECKPOINT, CONVERGE = 1, 2, 3, 4, 5
OK, NON_FINITE, UNSTABLE, INTERNAL = 0, 1, 2, 3
# Subscriber buffer, subscribers per port, samples held: as interfaces/src/ipc.rs.
BUFFER, SUBSCRIBERS, HELD = 4, 2, 1
# Event mode: poll this long, then sleep on the port's event, rechecking at least this often.
RECHECK = 0.05


class Vec3(ctypes.Structure):
    _fields_ = [("v", ctypes.c_double * 3)]

    @staticmethod
    def type_name():
        return "cosim.Vec3"


class Marker(ctypes.Structure):
    _fields_ = [("position", ctypes.c_double * 3), ("weight", ctypes.c_double)]

    @staticmethod
    def type_name():
        return "cosim.Marker"


class Status(ctypes.Structure):
    _fields_ = [("code", ctypes.c_uint32), ("index", ctypes.c_uint32)]

    @staticmethod
    def type_name():
        return "cosim.Status"


class Header(ctypes.Structure):
    _fields_ = [
        ("run_id", ctypes.c_uint64),
        ("step", ctypes.c_uint64),
        ("time", ctypes.c_double),
        ("dt", ctypes.c_double),
        ("iteration", ctypes.c_uint64),
        ("count", ctypes.c_uint64),
        ("status", Status),
    ]

    @staticmethod
    def type_name():
        return "cosim.Header"


class Command(ctypes.Structure):
    _fields_ = [
        ("kind", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("step", ctypes.c_uint64),
        ("time", ctypes.c_double),
        ("dt", ctypes.c_double),
    ]

    @staticmethod
    def type_name():
        return "cosim.Command"


class Report(ctypes.Structure):
    _fields_ = [
        ("kind", ctypes.c_uint32),
        ("code", ctypes.c_uint32),
        ("step", ctypes.c_uint64),
        ("wait_ns", ctypes.c_uint64),
        ("compute_ns", ctypes.c_uint64),
        ("publish_ns", ctypes.c_uint64),
        ("values", ctypes.c_double * REPORT_VALUES),
        ("message", ctypes.c_uint8 * REPORT_MESSAGE),
        ("compute_cpu_ns", ctypes.c_uint64),
        ("publish_cpu_ns", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name():
        return "cosim.Report"


# The sizes docs/ports.md fixes: a mismatch would be refused by iceoryx2 at open, but say why.
for _t, _size in [(Vec3, 24), (Marker, 32), (Header, 56), (Command, 32), (Report, 552)]:
    assert ctypes.sizeof(_t) == _size and ctypes.alignment(_t) == 8, _t.type_name()

# A state file (docs/ports.md): the magic, the step and the run id (u64, little-endian), then
# the model's state.
STATE_MAGIC = b"COSIMST1"
STATE_HEADER = 24

ELEMENTS = {"Vec3": Vec3, "Marker": Marker}
FLOATS = {Vec3: 3, Marker: 4}


class ProtocolError(Exception):
    """The run cannot go on: said in the report, then the node exits."""


class Fault(Exception):
    """A step's fault (code, message): reported, then the node exits."""

    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


class Ports:
    """One process's iceoryx2 node in the run `run_id` and its ports (docs/ports.md)."""

    def __init__(self, run_id, who, spin):
        iox2.set_log_level(iox2.LogLevel.Error)
        self.run_id = run_id
        self.spin = spin
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(f"cosim-{run_id:016x}-{who}"))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )

    def _service(self, port, element):
        name = iox2.ServiceName.new(f"cosim/{self.run_id:016x}/{port}")
        return (
            self.node.service_builder(name)
            .publish_subscribe(iox2.Slice[element])
            .user_header(Header)
            .enable_safe_overflow(False)
            .subscriber_max_buffer_size(BUFFER)
            .history_size(0)
            .max_publishers(1)
            .max_subscribers(SUBSCRIBERS)
            .subscriber_max_borrowed_samples(HELD)
            .open_or_create()
        )

    def _event(self, port):
        name = iox2.ServiceName.new(f"cosim/{self.run_id:016x}/{port}/sent")
        return self.node.service_builder(name).event().open_or_create()

    def publisher(self, port, element, count):
        return Out(self, port, element, count)

    def subscriber(self, port, element):
        return In(self, port, element)


class Out:
    """A port this node publishes: slices of up to `count` elements, written in place."""

    def __init__(self, ports, port, element, count):
        self.port, self.element, self.count, self.run_id = port, element, count, ports.run_id
        self.publisher = (
            ports._service(port, element)
            .publisher_builder()
            .initial_max_slice_len(max(count, 1))
            .max_loaned_samples(HELD)
            .allocation_strategy(iox2.AllocationStrategy.Static)
            .backpressure_strategy(iox2.BackpressureStrategy.RetryUntilDelivered)
            .create()
        )
        self.notifier = ports._event(port).notifier_builder().create()

    def send(self, data, step, time_, dt, iteration=0):
        """Publish `data` (bytes, or a float64 array of count × the element's floats)."""
        raw = data if isinstance(data, (bytes, bytearray)) else np.ascontiguousarray(
            data, dtype=np.float64).tobytes()
        size = ctypes.sizeof(self.element)
        n = len(raw) // size
        if n * size != len(raw) or n > max(self.count, 1):
            raise ProtocolError(f"{self.port}: {len(raw)} bytes is not a message of at most "
                                f"{self.count} {self.element.type_name()}")
        # Connect to subscribers that appeared since the last send (the coordinator's are
        # there before this node starts, but a first message must not miss them).
        self.publisher.update_connections()
        sample = self.publisher.loan_slice_uninit(n)
        if n:
            ctypes.memmove(sample.payload_ptr, raw, len(raw))
        header = Header(run_id=self.run_id, step=step, time=time_, dt=dt,
                        iteration=iteration, count=n)
        # Into the sample's header in place (assigning `.contents` would only rebind the
        # pointer).
        ctypes.memmove(sample.user_header_ptr, ctypes.byref(header), ctypes.sizeof(Header))
        sample.assume_init().send()
        self.notifier.notify()


class In:
    """A port this node subscribes to; `receive` returns (header, a copy of the elements)."""

    def __init__(self, ports, port, element):
        self.port, self.element, self.spin = port, element, ports.spin
        self.subscriber = ports._service(port, element).subscriber_builder().create()
        self.listener = ports._event(port).listener_builder().create()
        self.last = None

    def receive(self, timeout, watch=None):
        deadline = time.monotonic() + timeout
        started = time.monotonic()
        while True:
            sample = self.subscriber.receive()
            if sample is not None:
                h = sample.user_header().contents
                header = Header.from_buffer_copy(h)
                size = ctypes.sizeof(self.element)
                raw = ctypes.string_at(sample.payload_ptr, header.count * size)
                sample.delete()
                return header, raw
            now = time.monotonic()
            if now >= deadline:
                raise TimeoutError(f"{self.port}: nothing within {timeout} s")
            if watch is not None:
                watch()
            if now - started < self.spin:
                continue
            nap = min(deadline - now, RECHECK)
            self.listener.timed_wait(iox2.Duration.from_secs_f64(nap))

    def receive_numbered(self, run_id, timeout, watch):
        """The next message, which must be of this run and follow the previous one on the port:
        (step, iteration) as (s, i + 1) or (s + 1, 0)."""
        h, raw = self.receive(timeout, watch)
        number = (h.step, h.iteration)
        last = self.last
        follows = last is None or number in ((last[0], last[1] + 1), (last[0] + 1, 0))
        if h.run_id != run_id or not follows:
            raise ProtocolError(f"{self.port}: message of run {h.run_id:x} numbered {number} "
                                f"(step, iteration) after {last} (run {run_id:x})")
        self.last = number
        return h, raw


def floats(raw, element):
    """The message's elements as an array of (count, floats per element)."""
    return np.frombuffer(raw, dtype=np.float64).reshape(-1, FLOATS[element]).copy()


class Model:
    """What `serve` asks of a model (all arrays float64; a port's value is (count, 3) for Vec3,
    (count, 4) for Marker: position and weight)."""

    def description(self):
        """The model description (docs/ports.md): name, model, ports, capabilities,
        diagnostics."""
        raise NotImplementedError

    def initialise(self, inputs):
        """Leave initialisation with the inputs marked initial ({port: array})."""
        raise NotImplementedError

    def initial_outputs(self):
        """{port: array} of the outputs marked initial."""
        raise NotImplementedError

    def keep_step_start(self):
        raise NotImplementedError

    def return_to_step_start(self):
        raise NotImplementedError

    def step(self, dt, inputs, iteration):
        """Advance by dt from the step's start: returns ({port: array} of every output, [the
        diagnostics' values in the description's order])."""
        raise NotImplementedError

    def converge(self, inputs):
        """(relative residual, absolute residual, columns used) of the iteration just taken,
        from the other node's answer to it."""
        raise NotImplementedError

    def get_state(self):
        """bytes"""
        raise NotImplementedError

    def set_state(self, state):
        raise NotImplementedError


def port(name, causality, element, count, units, initial):
    """One port of a model description."""
    return {"name": name, "causality": causality, "element": element, "count": count,
            "units": units, "initial": initial}


def injection(node):
    """COSIM_FAULT=<node>:<nan|hang|exit>:<step>: the fault a conformance check asks for."""
    spec = os.environ.get("COSIM_FAULT", "").split(":")
    if len(spec) != 3 or spec[0] != node or spec[1] not in ("nan", "hang", "exit"):
        return None
    try:
        return spec[1], int(spec[2])
    except ValueError:
        return None


def arguments(argv=None):
    """The node command line of docs/ports.md (what `cosim run` passes)."""
    p = argparse.ArgumentParser(description="A cosim node; normally started by `cosim run`")
    p.add_argument("--scene", required=True)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--run-id", type=lambda s: int(s, 16))
    g.add_argument("--attach", type=lambda s: int(s, 16))
    p.add_argument("--core", type=int)
    p.add_argument("--spin", action="store_true")
    p.add_argument("--spin-us", type=int, default=200)
    p.add_argument("--idle-timeout", type=float, default=120.0)
    p.add_argument("--checkpoint-dir")
    p.add_argument("--restore")
    return p.parse_args(argv)


def scene(args):
    with open(args.scene, "rb") as f:
        return tomllib.load(f)


def serve(node, make_model, argv=None):
    """The whole of a node program: parse the arguments, build the model from the scene, join
    the run and answer commands until Stop (exit status 0) or a failure (reported, then exit
    status 1)."""
    args = arguments(argv)
    spawned = args.run_id is not None
    run_id = args.run_id if spawned else args.attach
    parent = os.getppid() if spawned else None
    if spawned:
        # The coordinator stops its nodes itself and finalises the records.
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_IGN)
    if args.core is not None:
        os.sched_setaffinity(0, {args.core})
    try:
        model = make_model(scene(args))
    except Exception as e:  # the scene this model cannot run: say so and exit
        print(f"{node}: {e}", file=sys.stderr)
        return 1
    try:
        return _serve(node, model, args, run_id, parent)
    except Exception as e:
        print(f"{node}: {e}", file=sys.stderr)
        return 1


def _serve(node, model, args, run_id, parent):
    d = model.description()
    if len(d["diagnostics"]) > REPORT_VALUES:
        raise ProtocolError(f"{len(d['diagnostics'])} diagnostics; a report carries at most "
                            f"{REPORT_VALUES}")
    ports = Ports(run_id, node, float("inf") if args.spin else args.spin_us * 1e-6)
    inputs, outputs = {}, {}
    for p in d["ports"]:
        element = ELEMENTS[p["element"]]
        if p["causality"] == "Input":
            inputs[p["name"]] = (p, ports.subscriber(p["name"], element))
        elif p["causality"] == "Output":
            outputs[p["name"]] = (p, ports.publisher(p["name"], element, p["count"]))
    control = ports.subscriber(f"control/{node}", Command)
    report = ports.publisher(f"report/{node}", Report, 1)
    text = json.dumps(d).encode()
    # Kept for the node's life: a publisher that is gone takes its unread samples with it.
    describe = ports.publisher(f"describe/{node}", ctypes.c_uint8, len(text))
    describe.send(text, 0, 0.0, 0.0)
    fault = injection(node)
    idle = args.idle_timeout

    def watch():
        if parent is not None and os.getppid() != parent:
            raise ProtocolError(f"the coordinator (process {parent}) is gone")

    def receive(initial):
        got = {}
        for name, (p, port) in inputs.items():
            if initial and not p["initial"]:
                continue
            _, raw = port.receive_numbered(run_id, idle, watch)
            got[name] = floats(raw, port.element)
        return got

    def send(values, step, t, dt, iteration, initial=False):
        for name, (p, port) in outputs.items():
            if initial and not p["initial"]:
                continue
            port.send(values[name], step, t, dt, iteration)

    held = None
    while True:
        try:
            h, raw = control.receive(idle, watch)
        except TimeoutError:
            raise ProtocolError(f"no command from the coordinator within {idle} s: it is gone")
        cmd = Command.from_buffer_copy(raw)
        if h.run_id != run_id:
            raise ProtocolError(f"command of run {h.run_id:x}, not {run_id:x}")
        answer = Report(kind=cmd.kind, step=cmd.step)
        started = time.monotonic_ns()
        error = None
        try:
            if cmd.kind == INITIALISE:
                if cmd.reserved == RESTORE:
                    if not args.restore:
                        raise ProtocolError("asked to restore, but given no state (--restore)")
                    with open(args.restore, "rb") as f:
                        data = f.read()
                    # The state file's header (docs/ports.md): magic, step, run id.
                    if len(data) < STATE_HEADER or data[:8] != STATE_MAGIC:
                        raise ProtocolError(f"state {args.restore}: not a cosim state file")
                    step = int.from_bytes(data[8:16], "little")
                    if step != cmd.step:
                        raise ProtocolError(
                            f"state {args.restore} holds step {step}, the run restarts at step {cmd.step}")
                    model.set_state(data[STATE_HEADER:])
                got = receive(True)
                model.initialise(got)
                send(model.initial_outputs(), cmd.step, cmd.time, cmd.dt, 0, initial=True)
            elif cmd.kind == STEP:
                iteration = cmd.reserved & ~ITERATIVE
                got = held if held is not None else receive(False)
                held = None
                t1, c1 = time.monotonic_ns(), time.process_time_ns()
                answer.wait_ns = t1 - started
                if iteration > 0:
                    model.return_to_step_start()
                elif cmd.reserved & ITERATIVE:
                    model.keep_step_start()
                if fault is not None and fault[1] == cmd.step:
                    if fault[0] == "hang":
                        while True:
                            time.sleep(3600)
                    if fault[0] == "exit":
                        os._exit(3)
                out, values = model.step(cmd.dt, got, iteration)
                if fault is not None and fault[0] == "nan" and fault[1] == cmd.step:
                    first = next(iter(outputs))
                    out[first] = out[first].copy()
                    out[first][0, 0] = np.nan
                for name, v in out.items():
                    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
                    if bad.size:
                        raise Fault(NON_FINITE, f"output {name} element {bad[0]} is not finite")
                t2, c2 = time.monotonic_ns(), time.process_time_ns()
                answer.compute_ns = t2 - t1
                answer.compute_cpu_ns = c2 - c1
                for k, v in enumerate(values[:REPORT_VALUES]):
                    answer.values[k] = v
                send(out, cmd.step + 1, cmd.time + cmd.dt, cmd.dt, iteration)
                answer.publish_ns = time.monotonic_ns() - t2
                answer.publish_cpu_ns = time.process_time_ns() - c2
            elif cmd.kind == CONVERGE:
                got = receive(False)
                t1, c1 = time.monotonic_ns(), time.process_time_ns()
                answer.wait_ns = t1 - started
                residual, absolute, columns = model.converge(got)
                answer.compute_ns = time.monotonic_ns() - t1
                answer.compute_cpu_ns = time.process_time_ns() - c1
                answer.values[0], answer.values[1], answer.values[2] = residual, absolute, columns
                held = got
            elif cmd.kind == CHECKPOINT:
                if not args.checkpoint_dir:
                    raise ProtocolError("asked to checkpoint, but given no --checkpoint-dir")
                path = os.path.join(args.checkpoint_dir, f"{node}-{cmd.step}.state")
                with open(path + ".partial", "wb") as f:
                    f.write(STATE_MAGIC + cmd.step.to_bytes(8, "little") + run_id.to_bytes(8, "little"))
                    f.write(model.get_state())
                os.replace(path + ".partial", path)
            elif cmd.kind != STOP:
                raise ProtocolError(f"unknown command {cmd.kind}")
        except Fault as e:
            answer.code, error = e.code, e
        except Exception as e:  # reported as an internal error, then the node exits
            answer.code, error = INTERNAL, e
        if error is not None:
            text = f"{node}: step {cmd.step}: {error}".encode()[:REPORT_MESSAGE]
            ctypes.memmove(answer.message, text, len(text))
        report.send(bytes(answer), cmd.step, cmd.time, cmd.dt)
        if error is not None:
            raise ProtocolError(str(error))
        if cmd.kind == STOP:
            return 0
