"""`rehabflow emulate`: device emulators to run graphs and tests against without hardware."""
from __future__ import annotations

import threading
from pathlib import Path

import click

from ..errors import Loc, UserError
from ..signals import Terminated, terminate_on_sigterm
from .app import cli

# Commands import what they run when they run, not when the CLI starts (the emulator's modules:
# ~50 ms that no other command needs).


@cli.group(help="Device emulators on this machine (a pseudo-terminal per serial device).")
def emulate():
    pass


@emulate.command(help="A Hasomed Rehastim2 (ScienceMode2) on a pseudo-terminal: prints its port "
                      "and runs until Ctrl-C. It sends Init every 0.5 s until a PC answers, keeps "
                      "its own 1.2 s watchdog and logs every pulse it would have delivered.")
@click.option("--record", type=click.Path(), metavar="FILE.jsonl",
              help="log every pulse, packet and state change to this JSON-lines file (new)")
@click.option("--answer-delay", type=float, default=0.010, show_default=True, metavar="SECONDS",
              help="time to answer a command (the device: at most 0.1 s)")
@click.option("--short-intervals", type=click.Choice(["clamp", "reject"]), default="clamp",
              show_default=True, help="a main or inter-pulse interval under 8 ms: clamp to 8 ms, or reject (-2)")
@click.option("--accept-empty-list", is_flag=True, help="accept an InitChannelListMode without channels")
@click.option("--allow-reinit", is_flag=True, help="accept InitChannelListMode while initialized or started")
@click.option("--answer-before-connect", is_flag=True, help="answer commands before the InitAck")
@click.option("-v", "--verbose", is_flag=True, help="print every packet received and sent")
def rehastim2(record, answer_delay, short_intervals, accept_empty_list, allow_reinit,
              answer_before_connect, verbose):
    from blocks.io.rehastim2.device import DeviceOptions
    from blocks.io.rehastim2.emulator import Rehastim2Emulator

    if record and Path(record).exists():
        raise UserError(f"{record} exists; a log is never overwritten", loc=Loc(str(record)),
                        hint="choose another name with --record FILE.jsonl")
    options = DeviceOptions(answer_delay=answer_delay, short_intervals=short_intervals,
                            empty_channel_list="accept" if accept_empty_list else "reject",
                            allow_reinit=allow_reinit, answer_before_connect=answer_before_connect)

    def show(t, what):
        click.echo(f"{t:10.3f} s  {what}", err=True)

    terminate_on_sigterm()
    emulator = Rehastim2Emulator(options, record=record, on_event=show)
    if verbose:
        def listener(kind, item, base=emulator.device.listener):
            base(kind, item)
            if kind in ("received", "sent"):
                text = item.problem or repr(item.packet)
                show(item.t, f"{'<-' if kind == 'received' else '->'} {item.wire.hex(' ')}  {text}")
        emulator.device.listener = listener
    click.echo(emulator.port)
    click.echo(f"rehastim2 emulator on {emulator.port} (460800 8E1; Ctrl-C stops)", err=True)
    try:
        threading.Event().wait()
    except (KeyboardInterrupt, Terminated):
        pass
    finally:
        emulator.close()
    device = emulator.device
    click.echo(f"rehastim2 emulator stopped: {len(device.received)} frames received, "
               f"{len(device.sent)} sent, {len(device.pulses)} pulses"
               + (f"; log in {record}" if record else ""), err=True)
