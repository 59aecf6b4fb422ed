"""``modman stream-serve`` (a scripted robot on the stream) and ``modman stream-check`` (its timing)."""

from __future__ import annotations

import signal
import sys
import threading
from typing import Any

import click

from modman.cli._common import emit_json, get_assembly, get_catalog, rich_console
from modman.cli._options import (
    catalog_option,
    host_option,
    json_option,
    number_option,
    port_option,
    realtime_option,
    seconds_option,
)
from modman.errors import ModmanError


def _rate_option(help: str) -> Any:
    """``--rate HZ``: frames per second of a stream server, 1 to 1000."""
    return number_option("--rate", low=1.0, high=1000.0, default=100.0, help=help)


def _stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM, so the command can shut down cleanly."""
    stop = threading.Event()

    def handler(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


@click.command("stream-serve")
@click.argument("codes", nargs=-1, required=True, metavar="CODES...")
@port_option("--port", default=None, help="TCP port (default 5800; 0: a free one).")
@host_option
@_rate_option("Frames per second.")
@seconds_option(
    "--switch-every", at_least=0.1, help="Seconds between topology changes (cycles through CODES)."
)
@seconds_option(
    "--lag",
    at_most=5.0,
    default=0.0,
    help="Readings lag the commanded motion by S seconds; the frames then carry q_ref.",
)
@seconds_option("--duration", help="Stop after S seconds (default: until Ctrl-C).")
@realtime_option()
@catalog_option
def stream_serve_cmd(
    codes: tuple[str, ...],
    port: int | None,
    host: str,
    rate: float,
    switch_every: float | None,
    lag: float,
    duration: float | None,
    realtime: bool,
    catalog_path: str | None,
) -> None:
    """Serve a scripted joint motion of CODES on the stream (what the master will publish).

    Each CODES is connection codes or an assembly file; with several and --switch-every the
    topology cycles through them. The first line printed names the address, e.g.
    "modman stream: serving ... on 127.0.0.1:5800 at 100 Hz".
    """
    from modman.stream import DEFAULT_PORT, ScriptedSource, StreamServer

    catalog = get_catalog(catalog_path)
    strings = [get_assembly(c, catalog_path).codes() for c in codes]
    source = ScriptedSource(strings, switch_every_s=switch_every, lag_s=lag, catalog=catalog)
    stop = _stop_on_signals()
    server = StreamServer(
        source, host=host, port=DEFAULT_PORT if port is None else port, rate_hz=rate, realtime=realtime
    )
    with server:
        where = f"{server.host}:{server.port}"
        rt = "" if not realtime else f", real-time priority {server.realtime_refused or 'granted'}"
        click.echo(f"modman stream: serving {strings[0]} on {where} at {rate:g} Hz{rt} (Ctrl-C stops)")
        sys.stdout.flush()
        stop.wait(duration)
        s = server.stats
    click.echo(
        f"modman stream: stopped after {s.ticks} ticks, {s.frames_sent} frames sent, "
        f"{s.frames_dropped} dropped, {s.skipped_ticks} ticks skipped, {s.clients_total} clients"
    )


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


@click.command("stream-check")
@seconds_option("--duration", at_least=0.5, default=60.0, help="Seconds to measure.")
@click.option(
    "--connect",
    "address",
    default=None,
    metavar="HOST:PORT",
    help="Measure a running server instead of starting one.",
)
@click.option(
    "--codes", default=None, help="Codes the started server streams (default: the paper's 6-DOF arm)."
)
@_rate_option("Rate of the started server.")
@click.option(
    "--strict",
    is_flag=True,
    help="Exit with status 1 when the p99 period misses the target or frames were lost.",
)
@realtime_option("Applies to the client and the started server.")
@catalog_option
@json_option
def stream_check_cmd(
    duration: float,
    address: str | None,
    codes: str | None,
    rate: float,
    strict: bool,
    realtime: bool,
    catalog_path: str | None,
    as_json: bool,
) -> None:
    """Measure the stream: received-frame period (p50, p99, max), latency, lost frames.

    Without --connect it starts `modman stream-serve` as a separate process on a free local port
    (as the master is a separate program) and follows it for --duration seconds after a 0.5 s
    warm-up. The target at 100 Hz is a p99 period within 10 +/- 2 ms. A benchmark, not a test:
    the numbers depend on the load of the machine.
    """
    from modman import PAPER_6DOF
    from modman.stream.check import measure, probe, spawn_server
    from modman.stream.client import parse_address

    proc = None
    if address is None:
        proc, address = spawn_server(
            codes or PAPER_6DOF, rate_hz=rate, catalog_path=catalog_path, realtime=realtime
        )
    else:
        parse_address(address, option="--connect")
        probe(address)  # a closed port is an error line, with nothing printed before it
    try:
        if not as_json:
            click.echo(f"stream-check: following {address} for {duration:g} s ...", err=True)
        report = measure(address, duration_s=duration, rate_hz=rate, realtime=realtime)
    finally:
        if proc is not None:
            proc.terminate()
            try:
                proc.wait(timeout=5.0)
            except Exception:
                proc.kill()
    report["server"] = "started (modman stream-serve)" if proc is not None else "external"
    if as_json:
        emit_json(report)
    else:
        from rich.table import Table

        table = Table(title=f"stream {address}: {report['frames']} frames in {duration:g} s")
        for col in ("ms", "p50", "p99", "max", "min", "mean"):
            table.add_column(col, justify="left" if col == "ms" else "right")
        for label, key in (
            ("received period", "period_ms"),
            ("send period", "send_period_ms"),
            ("latency", "latency_ms"),
        ):
            r = report[key]
            table.add_row(label, *(_fmt(r[k]) for k in ("p50", "p99", "max", "min", "mean")))
        console = rich_console()
        console.print(table)
        lo, hi = report["target_p99_period_ms"]
        verdict = "within" if report["within_target"] else "MISSES"
        console.print(
            f"lost frames {report['lost_frames']}, skipped ticks {report['skipped_ticks']}, bad frames "
            f"{report['dropped_bad_frames']}, reconnects {report['reconnects']}; p99 period {verdict} "
            f"the target [{lo:g}, {hi:g}] ms; client real-time priority: {report['client_realtime']}"
        )
    if strict and (not report["within_target"] or report["lost_frames"] or report["skipped_ticks"]):
        raise SystemExit(1)
    if report["frames"] == 0:
        raise ModmanError(f"stream-check: no frames received from {address}")
