"""The commands on puppets: ``calibrate``, ``capture``, ``scan`` and ``sim feetech``.

Handlers import what they use when they run, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import sys

from penpuppet.cli.args import (
    UsageError,
    add_layer,
    add_output,
    add_puppet,
    add_record,
    add_seconds,
    add_show,
    add_start,
    append_at,
    layer_arg,
    puppet_arg,
    record_arg,
    show_arg,
)
from penpuppet.cli.completion import completes, shows_and_rigs
from penpuppet.puppet.names import OUTPUTS  # the table alone: light, for --help

FAMILIES = ("sts3215", "scs0009")  # the Feetech models we speak (puppet/feetech/tables.py)
# for the help, which loads no output: the outputs whose descriptor calibrates, reads back
GUIDED = tuple(name for name, entry in OUTPUTS.items() if entry.calibrates)
READ_BACK = tuple(name for name, entry in OUTPUTS.items() if entry.reads_back)


def setup_calibrate(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Guided calibration, one channel at a time, on the real output. Servos that report "
        "where they are (Feetech): torque off, hold the joint at its centre, press Enter, "
        "move it through its range, press Enter (the range goes into the servo's limits "
        "too). PWM servos (PCA9685): nudge each channel to its centre and to each end. "
        "Writes the calibrated puppet file."
    )
    p.epilog = "example: penpuppet calibrate dog --output feetech:/dev/ttyUSB0 -o dog.puppet.json"
    what = p.add_argument("puppet", help="a puppet file, a show, or a rig (bundled name or file)")
    completes(what, shows_and_rigs)
    add_output(p, GUIDED, required=True)
    p.add_argument(
        "-o",
        "--out",
        metavar="FILE",
        help="the puppet file to write "
        "(default: the puppet file given, else RIG-BACKEND.puppet.json)",
    )
    p.set_defaults(func=cmd_calibrate)


def _ask(prompt: str) -> str:
    sys.stderr.write(prompt + ("" if prompt.endswith(" ") else "\n> "))
    sys.stderr.flush()
    line = sys.stdin.readline()
    if not line:
        raise UsageError("calibration cut short: no more input")
    return line.rstrip("\n")


def cmd_calibrate(args: argparse.Namespace) -> int:
    from penpuppet.fileio import check_replaceable, check_writable, output_target
    from penpuppet.puppet import descriptor, descriptors
    from penpuppet.puppet.calibrate import CalibrationError
    from penpuppet.puppet.files import PUPPET_FORMAT, save_puppet
    from penpuppet.show.puppets import calibration_source

    backend = args.output.split(":", 1)[0]
    guided = [d.name for d in descriptors() if d.calibrate is not None]
    if backend not in guided:
        drives = " or ".join(f"{name}:" for name in guided)
        raise UsageError(f"--output {args.output}: calibrate drives {drives} outputs")
    source = args.puppet
    found = calibration_source(source, backend)
    puppet, rig_ref = found.puppet, found.rig_ref
    if puppet.backend != backend:
        raise UsageError(f"{source} is a {puppet.backend} puppet; --output is {args.output}")
    out = args.out or found.file
    check_writable(out, probe=True)  # before the guided session, not after it
    check_replaceable(out, output_target(out), PUPPET_FORMAT)  # not over a show, say
    calibrate = descriptor(backend).calibrate
    assert calibrate is not None
    try:
        result = calibrate(args.output, puppet, _ask)
    except CalibrationError as e:
        raise UsageError(str(e)) from None
    save_puppet(result, rig_ref, out)
    for c in result.channels:
        print(
            f"{c.address:>4} {c.drive:12} centre {c.neutral:8.1f}  range {c.minimum:8.1f} .. "
            f"{c.maximum:8.1f}"
        )
    print(f"wrote {out}" + (" (and the limits into the servos)" if backend == "feetech" else ""))
    return 0


def setup_capture(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Records the puppet moved by hand as a take: the servos' torque goes off, their "
        "positions are read back through the calibration and journaled as they come, and "
        "the take is saved into the show when Ctrl-C (or --seconds) ends it."
    )
    p.epilog = "example: penpuppet capture walk --output feetech:/dev/ttyUSB0 --record mine.json"
    add_show(p)
    add_output(p, READ_BACK, required=True)
    add_record(p, required=True)
    add_layer(p, "record into", "the first layer of captured takes only, else a new one, captured")
    add_start(p)
    add_seconds(p)
    add_puppet(p)
    p.set_defaults(func=cmd_capture)


def cmd_capture(args: argparse.Namespace) -> int:
    from pathlib import Path

    from penpuppet.perform.takes import ChannelTake
    from penpuppet.puppet import descriptor, descriptors
    from penpuppet.puppet.files import puppet_for
    from penpuppet.stage.capture import capture

    backend = args.output.split(":", 1)[0]
    readable = [d.name for d in descriptors() if d.readable is not None]
    if backend not in readable:
        needs = " or ".join(f"{name}:" for name in readable)
        raise UsageError(f"capture reads servos back: it needs a {needs} output")
    read_back = descriptor(backend).readable
    assert read_back is not None
    lock = record_arg(args, args.show)
    try:
        show = show_arg(args.show, quiet=True)
        puppet = puppet_arg(args, show.rig) or puppet_for(show.rig, backend, show.puppet)
        placed = layer_arg(args, show, captured=tuple(c.drive for c in puppet.channels))
        start = append_at(show) if args.start is None else args.start
        print(
            "torque off: move the puppet by hand; Ctrl-C ends the take", file=sys.stderr, flush=True
        )
        result = capture(
            show,
            Path(args.record),
            puppet,
            read_back(args.output, puppet),
            layer=placed.layer,
            start=start,
            seconds=args.seconds,
            lock=lock,
        )
    finally:
        if lock is not None:
            lock.drop()
    take = result.layer(placed.layer.name).takes[-1]
    assert isinstance(take, ChannelTake)  # what a capture records
    print(
        f"recorded {len(take.samples)} samples ({take.samples.duration:.2f} s) of "
        f"{len(take.channels)} channels into layer {placed.layer.name!r} of {args.record}"
    )
    return 0


def _servo_ids(text: str) -> list[int]:
    from penpuppet.puppet.feetech.sim import parse_ids  # numpy comes with puppet/

    try:
        return parse_ids(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def setup_scan(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Pings each ID on a Feetech bus and lists the servos that answer: model, position, "
        "voltage, temperature and the errors they report. Exit 1 when none answers."
    )
    p.epilog = "example: penpuppet scan feetech:/dev/ttyUSB0 --ids 1-12"
    p.add_argument(
        "spec",
        metavar="feetech:PORT[@BAUD]",
        help="the bus: its serial port, at 1000000 baud unless @BAUD says otherwise",
    )
    p.add_argument(
        "--model",
        default="sts3215",
        choices=FAMILIES,
        help="the family to speak (STS and SCS differ in byte order)",
    )
    p.add_argument(
        "--ids", type=_servo_ids, default=list(range(0, 254)), help="IDs to try (default all)"
    )
    p.set_defaults(func=cmd_scan)


def cmd_scan(args: argparse.Namespace) -> int:
    from penpuppet.puppet.errors import OutputError
    from penpuppet.puppet.feetech import parse_spec
    from penpuppet.puppet.feetech.protocol import error_names
    from penpuppet.puppet.feetech.scan import model_of, scan_bus

    port, baud = parse_spec(args.spec)
    bus = scan_bus(port, baud, args.model)
    bus.open()
    found = 0
    try:
        print(f"{'id':>3}  {'model':10} {'position':>8} {'voltage':>7} {'temp':>5}")
        for ident in args.ids:
            number = bus.ping(ident)
            if number is None:
                continue
            found += 1
            model = model_of(number)
            if model is None:
                print(f"{ident:>3}  {'unknown':10} (model number {number}: not a family we speak)")
                continue
            name = model.name
            if model is not bus.model:
                print(f"{ident:>3}  {name:10} (another family: scan with --model {name})")
                continue
            try:
                status = bus.status(ident)  # position, voltage, temperature: one READ
            except OutputError as e:
                print(f"{ident:>3}  {name:10} (answers pings, but {e.args[0].split(': ', 1)[1]})")
                continue
            pos, volts, temp = int(status["position"]), status["voltage"], status["temperature"]
            bits = error_names(bus.errors.get(ident, 0))
            errors = f"  reports {', '.join(bits)}" if bits else ""
            print(f"{ident:>3}  {name:10} {pos:>8} {volts:>6.1f}V {temp:>4.0f}C{errors}")
    finally:
        bus.close()
    print(f"{found} servo(s) on {port} at {baud} baud", file=sys.stderr)
    return 0 if found else 1


def setup_sim_feetech(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Emulates a bus of Feetech servos (their control tables, packets and replies, and "
        "faults on demand) behind a pseudo-terminal: it prints pty: PATH; drive it with "
        "--output feetech:PATH. Ctrl-C stops."
    )
    p.epilog = "example: penpuppet sim feetech --ids 1-6 --faults drop=0.01,seed=1"
    p.add_argument("--ids", default="1-12", help="servo IDs, like 1-12 or 1,3,5 (default 1-12)")
    p.add_argument(
        "--model", default="sts3215", choices=FAMILIES, help="the servos' family (default: sts3215)"
    )
    p.add_argument(
        "--baud", type=int, default=1_000_000, help="the bus's baud rate (default: 1000000)"
    )
    p.add_argument(
        "--faults",
        metavar="SPEC",
        help="drop=P,corrupt=P,garbage=P,silent=ID+ID,error=ID:BITS,seed=N",
    )
    p.add_argument(
        "--hand",
        metavar="FILE",
        help="move the servos as a hand would, as FILE says (JSON lines: moves in steps or "
        "degrees over seconds, waits for a read or for the torque to go off, lines to say; "
        "host/docs/formats.md), printing hand: lines; - takes the steps from standard input "
        "as they are typed",
    )
    p.set_defaults(func=cmd_sim_feetech)


def cmd_sim_feetech(args: argparse.Namespace) -> int:
    import signal

    from penpuppet.puppet.feetech.hand import Hand, console, read_script
    from penpuppet.puppet.feetech.sim import Faults, FeetechEmulator, parse_ids
    from penpuppet.puppet.feetech.tables import MODELS

    ids = parse_ids(args.ids)
    faults = Faults.parse(args.faults)
    hand = None
    if args.hand is not None:  # read whole before the bus appears: a bad line starts nothing
        steps = [] if args.hand == "-" else read_script(args.hand, ids, MODELS[args.model])
        hand = Hand(
            steps,
            more=args.hand == "-",
            say=lambda line: print(line, flush=True),
            warn=lambda line: print(line, file=sys.stderr, flush=True),
        )
        if args.hand == "-":
            console(hand, ids, MODELS[args.model])
    emulator = FeetechEmulator(ids, args.model, faults, hand=hand)
    print(f"pty: {emulator.path}", flush=True)
    print(
        f"emulating {len(emulator.servos)} {args.model} servos (IDs {args.ids}) at "
        f"{args.baud} baud; Ctrl-C stops",
        file=sys.stderr,
        flush=True,
    )
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        emulator.run()
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()
    return 0
