"""Transport benchmark: raw zenoh between two processes vs a node-to-node hop (prints figures).

    python bench/transport_bench.py            # about a minute; figures move a lot on a busy VM

On loopback, in one run:

1. raw zenoh ping-pong between two processes (payload = one 1 ms frame: 20 samples × width 8
   float64 + the 48-byte header = 1328 B): one-way latency = round trip / 2, p50 and p99;
   and raw throughput (one publisher, one callback subscriber, BLOCK), messages/s;
2. a node-to-node hop through the full node machinery (NodeRunner: encode, put with attachment,
   zenoh channel, decode, checks, join by sample index, copy into the kernel's input frame):
   a white_noise node (20 kHz, frame 20, width 8) feeding a gain node.
   Latency: live at real time (1000 frames/s); one-way = consumer's "inputs ready" minus
   producer's "kernel done", both on CLOCK_MONOTONIC (shared by the processes of one machine).
   Throughput: the same hop as a simulation, as fast as the credit scheme allows, frames/s;
   CPU time per frame on each side (process CPU time, all threads, over the run);
3. a chain of 3 nodes (source → gain → gain), live: end-to-end from the source's kernel done to
   the last node's kernel done, against the same chain in one process (the kernel calls of the
   two downstream nodes back to back).

Targets (issues 3 and 15): hop p50 ≤ 1.5 × raw + 20 µs; hop p99 ≤ 1.5 × raw p99 and < 1 ms;
≥ 20,000 frames/s through one hop; the 3-node chain adds < 1 ms p99 over in-process. The hop's
time is also given in its three steps (producer, zenoh, consumer), to show where it goes.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import queue
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

PAYLOAD = 48 + 20 * 8 * 8
RATE, FRAME, WIDTH = 20000, 20, 8


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


# ------------------------------------------------------------------------ raw zenoh
def _ponger(endpoint, ready, orders):
    import zenoh
    from pipeline.transport.config import zenoh_config
    s = zenoh.open(zenoh_config(connect=[endpoint]))
    pub = s.declare_publisher("bench/pong", congestion_control=zenoh.CongestionControl.BLOCK)
    sub = s.declare_subscriber("bench/ping", lambda smp: pub.put(smp.payload.to_bytes()))
    count = [0]
    sink = s.declare_subscriber("bench/flood", lambda smp: count.__setitem__(0, count[0] + 1))
    ready.put("up")
    while True:
        msg = orders.get()
        if msg == "count":
            ready.put(count[0])
        elif msg == "quit":
            break
    del sub, sink
    s.close()


def raw_zenoh(rounds=3000):
    import zenoh
    from pipeline.loopback import free_port
    from pipeline.transport.config import zenoh_config
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    s = zenoh.open(zenoh_config(listen=[endpoint]))
    ctx = mp.get_context("spawn")
    ctl, orders = ctx.Queue(), ctx.Queue()
    child = ctx.Process(target=_ponger, args=(endpoint, ctl, orders), daemon=True)
    child.start()
    assert ctl.get(timeout=60) == "up"
    got = queue.SimpleQueue()
    sub = s.declare_subscriber("bench/pong", lambda smp: got.put(time.perf_counter_ns()))
    pub = s.declare_publisher("bench/ping", congestion_control=zenoh.CongestionControl.BLOCK)
    time.sleep(0.5)
    msg = bytes(PAYLOAD)
    for _ in range(200):
        pub.put(msg)
        got.get(timeout=5)
    rtt = np.empty(rounds)
    for i in range(rounds):
        t = time.perf_counter_ns()
        pub.put(msg)
        rtt[i] = got.get(timeout=5) - t
        time.sleep(0.0005)
    one_way = rtt / 2e3
    flood = s.declare_publisher("bench/flood", congestion_control=zenoh.CongestionControl.BLOCK)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < 2.0:
        for _ in range(1000):
            flood.put(msg)
        n += 1000
    time.sleep(0.5)
    orders.put("count")
    received = ctl.get(timeout=30)
    rate = received / (time.perf_counter() - start - 0.5)
    orders.put("quit")
    child.join(10)
    del sub
    s.close()
    return {"p50": np.percentile(one_way, 50), "p99": np.percentile(one_way, 99),
            "msgs_per_s": min(rate, n / 2.0), "sent": n, "received": received}


def _paced_sender(endpoint, n, ready):
    import zenoh
    from pipeline.transport.config import zenoh_config
    s = zenoh.open(zenoh_config(connect=[endpoint]))
    pub = s.declare_publisher("bench/paced", congestion_control=zenoh.CongestionControl.BLOCK)
    ready.put("up")
    ready.get()
    msg = bytearray(PAYLOAD)
    start = time.monotonic()
    for i in range(n):
        while time.monotonic() < start + i * 0.001:
            time.sleep(0.0002)
        msg[0:8] = time.monotonic_ns().to_bytes(8, "little")
        pub.put(bytes(msg))
    time.sleep(0.5)
    s.close()


def raw_paced(n=3000):
    """Raw zenoh in the hop's own pattern: one frame per ms, put → the subscriber's thread."""
    import zenoh
    from pipeline.loopback import free_port
    from pipeline.transport.config import zenoh_config
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    s = zenoh.open(zenoh_config(listen=[endpoint]))
    sub = s.declare_subscriber("bench/paced", zenoh.handlers.FifoChannel(4096))
    ctx = mp.get_context("spawn")
    ctl = ctx.Queue()
    child = ctx.Process(target=_paced_sender, args=(endpoint, n, ctl), daemon=True)
    child.start()
    assert ctl.get(timeout=60) == "up"
    time.sleep(0.5)
    ctl.put("go")
    lat = np.empty(n)
    for i in range(n):
        m = sub.recv().payload.to_bytes()
        lat[i] = time.monotonic_ns() - int.from_bytes(m[0:8], "little")
    child.join(10)
    s.close()
    lat = lat[50:] / 1e3
    return {"p50": pct(lat, 50), "p99": pct(lat, 99)}


# ------------------------------------------------------------------------ node hops
def chain_graph(nodes: int) -> dict:
    # a constant source: the figures are the transport's, not a kernel's (TET is reported)
    blocks = {"src": {"type": "constant", "value": [float(j) for j in range(WIDTH)]}}
    wires, chain = [], ["src"]
    for i in range(1, nodes):
        blocks[f"g{i}"] = {"type": "gain", "gain": 1.0 + i}
        chain.append(f"g{i}")
    wires.append(" -> ".join(chain))
    return {"graph": f"hop{nodes}", "rate": RATE, "frame": FRAME, "blocks": blocks, "wires": wires,
            "nodes": {("n0" if b == "src" else f"n{i}"): [b] for i, b in enumerate(chain)}}


def _node_proc(graph, name, session, samples, speed, listen, connect, out):
    from pipeline.validation import load_model
    from pipeline.transport.node_runner import NodeRunner
    from pipeline.runtime.pacing import LiveOptions
    from pipeline.transport.plan import RunPlan
    model = load_model(graph)
    plan = RunPlan(model, session, FRAME, samples, [], LiveOptions(speed, deadline=0.05))
    runner = NodeRunner(plan, name, listen=listen, connect=connect, trace=True, managed=True,
                        log=lambda t: None)
    runner.build()
    stamps = _stamp_the_hop(runner, len(plan.windows))
    cpu0 = [0.0]
    real_loop = runner._loop

    def timed_loop():
        cpu0[0] = _cpu()
        main = time.thread_time()
        real_loop()
        cpu0.append(_cpu())
        cpu0.append(time.thread_time() - main)
    runner._loop = timed_loop
    outcome = runner.run()
    cpu = cpu0[1] - cpu0[0] if len(cpu0) > 1 else float("nan")
    counters = runner._counters()
    counters["main_thread_cpu"] = cpu0[2] if len(cpu0) > 2 else float("nan")
    counters["published"], counters["received"] = stamps
    out.put((name, outcome.state, runner.trace_ns[0], runner.trace_ns[1], cpu, runner.counters.windows,
             counters))


def _stamp_the_hop(runner, windows: int):
    """CLOCK_MONOTONIC ns, per window: when its frames' puts returned (producer) and when its
    input frame reached the node's own code (consumer: zenoh's channel delivered it)."""
    published, received = np.zeros(windows, np.int64), np.zeros(windows, np.int64)
    real_publish, real_on_frame = runner._publish, runner._on_frame

    def publish(window, start, flags):
        real_publish(window, start, flags)
        published[window] = time.monotonic_ns()

    def on_frame(index, payload, attachment):
        at = time.monotonic_ns()
        real_on_frame(index, payload, attachment)
        received[runner.inputs[index].last_seq] = at
    runner._publish, runner._on_frame = publish, on_frame
    return published, received


def run_chain(nodes: int, samples: int, speed):
    from pipeline.loopback import free_port
    graph = chain_graph(nodes)
    session = f"bench-{os.getpid()}-{nodes}-{int(time.time() * 1000) % 100000}"
    ports = [f"tcp/127.0.0.1:{free_port()}" for _ in range(nodes)]
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    procs = []
    for i in range(nodes):
        procs.append(ctx.Process(target=_node_proc, args=(graph, f"n{i}", session, samples, speed,
                                                          [ports[i]], ports[:i], out), daemon=True))
    for p in procs:
        p.start()
    results = {}
    for _ in range(nodes):
        name, state, ready, done, cpu, windows, counters = out.get(timeout=600)
        results[name] = dict(state=state, ready=ready, done=done, cpu=cpu, windows=windows, counters=counters)
    for p in procs:
        p.join(30)
    return results


def in_process_chain(nodes: int, windows: int = 3000):
    """The same chain in one process: per window, the downstream kernels back to back."""
    from pipeline.validation import load_model
    from pipeline.runtime import Session
    model = load_model(chain_graph(nodes))
    session = Session(model, taps=[])     # no taps: nothing batched that this loop would not drain
    order = list(session.nodes.values())
    for node in order:
        node.open()
    lat = np.empty(windows)
    for w in range(windows):
        k0 = w * FRAME
        order[0].step(k0, FRAME)
        t = time.monotonic_ns()
        for node in order[1:]:
            for port in node.remote_inputs:
                producer, out = session._producer[port.signal]
                node.input_frame(port)[:FRAME] = producer.output_frame(out)
            node.step(k0, FRAME)
        lat[w] = time.monotonic_ns() - t
    return lat / 1e3


def pct(a, q):
    return float(np.percentile(a, q))


def _watcher(graph, session, endpoint, out):
    from pipeline.validation import load_model
    from pipeline.transport.node_runner import NodeRunner
    from pipeline.runtime.pacing import LiveOptions
    from pipeline.transport.plan import RunPlan
    plan = RunPlan(load_model(graph), session, FRAME, 3_600_000, [], LiveOptions(1.0, deadline=0.05))
    runner = NodeRunner(plan, "n1", connect=[endpoint], managed=True, log=lambda t: None)
    runner.run()
    out.put(runner.lost_log)


def _victim(graph, session, endpoint, out):
    from pipeline.validation import load_model
    from pipeline.transport.node_runner import NodeRunner
    from pipeline.runtime.pacing import LiveOptions
    from pipeline.transport.plan import RunPlan
    plan = RunPlan(load_model(graph), session, FRAME, 3_600_000, [], LiveOptions(1.0, deadline=0.05))
    runner = NodeRunner(plan, "n0", listen=[endpoint], managed=True, log=lambda t: None)
    real = runner._loop

    def loop():
        out.put("running")
        real()
    runner._loop = loop
    runner.run()


def kill_detection(rounds=5):
    """ms from SIGKILL of a node process to its peer node seeing its liveliness token go."""
    import signal as sig
    from pipeline.loopback import free_port
    graph = chain_graph(2)
    ctx = mp.get_context("spawn")
    times = []
    for r in range(rounds):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        session = f"kill-{os.getpid()}-{r}"
        out, ready = ctx.Queue(), ctx.Queue()
        victim = ctx.Process(target=_victim, args=(graph, session, endpoint, ready), daemon=True)
        watcher = ctx.Process(target=_watcher, args=(graph, session, endpoint, out), daemon=True)
        victim.start()
        watcher.start()
        assert ready.get(timeout=600) == "running"
        time.sleep(0.5)
        at = time.monotonic()
        os.kill(victim.pid, sig.SIGKILL)
        lost = out.get(timeout=60)
        watcher.join(30)
        times.append((lost[0][1] - at) * 1000 if lost else float("nan"))
    return times


def main():
    print(f"transport benchmark: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; "
          f"frame = {FRAME} samples × width {WIDTH} float64 at {RATE} Hz (1 ms), {PAYLOAD} B on the wire")
    raw = raw_zenoh()
    print(f"\nraw zenoh, two processes, {PAYLOAD} B: one-way (RTT/2) p50 {raw['p50']:.1f} µs, "
          f"p99 {raw['p99']:.1f} µs; throughput {raw['msgs_per_s']:,.0f} msgs/s")

    paced = raw_paced()
    print(f"raw zenoh, paced at 1000 msgs/s like the hop (put -> the subscriber's thread): "
          f"p50 {paced['p50']:.1f} µs, p99 {paced['p99']:.1f} µs")

    live = run_chain(2, samples=3 * RATE, speed=1.0)          # 3000 frames at real time
    a, b = live["n0"], live["n1"]
    hop = (b["ready"] - a["done"]) / 1e3
    hop = hop[50:]                                            # skip the start
    print(f"\nnode hop, live at real time ({len(hop)} frames): one-way p50 {pct(hop, 50):.1f} µs, "
          f"p99 {pct(hop, 99):.1f} µs, max {hop.max():.0f} µs; held {b['counters']['held']}, "
          f"late {b['counters']['late']}")

    skip = slice(50, None)
    steps = (("producer: kernel done -> its put returned", a["done"], a["counters"]["published"]),
             ("zenoh: put returned -> the consumer's code has it", a["counters"]["published"],
              b["counters"]["received"]),
             ("consumer: decode, check, join -> inputs ready", b["counters"]["received"], b["ready"]))
    for label, begin, end in steps:
        step = (end - begin)[skip] / 1e3
        print(f"  {label:<52} p50 {pct(step, 50):6.1f} µs, p99 {pct(step, 99):6.1f} µs")

    sim = run_chain(2, samples=60000 * FRAME, speed=None)      # 60,000 frames, as fast as possible
    a, b = sim["n0"], sim["n1"]
    span = (b["done"][-1] - a["done"][0]) / 1e9
    fps = b["windows"] / span
    per = lambda side: (side["cpu"] / side["windows"] * 1e6,
                        side["counters"]["main_thread_cpu"] / side["windows"] * 1e6,
                        side["counters"]["tet_us_mean"])
    print(f"node hop, simulation: {b['windows']:,} frames in {span:.2f} s = {fps:,.0f} frames/s")
    for label, side in (("producer", a), ("consumer", b)):
        total, main, tet = per(side)
        print(f"  CPU per frame, {label}: {total:.1f} µs (its node thread {main:.1f} µs, of which "
              f"kernel {tet:.1f} µs; the rest is zenoh's threads)")

    chain = run_chain(3, samples=3 * RATE, speed=1.0)
    e2e = ((chain["n2"]["done"] - chain["n0"]["done"]) / 1e3)[50:]
    local = in_process_chain(3)
    print(f"\n3-node chain, live: end-to-end p50 {pct(e2e, 50):.1f} µs, p99 {pct(e2e, 99):.1f} µs; "
          f"in one process p50 {pct(local, 50):.1f} µs, p99 {pct(local, 99):.1f} µs")

    killed = kill_detection()
    print(f"\nhealth: a SIGKILLed node seen gone by its peer after {', '.join(f'{t:.1f}' for t in killed)} ms "
          f"(median {np.median(killed):.1f} ms; target 100 ms)")

    rows = [
        ("hop p50 vs 1.5 × raw + 20 µs", pct(hop, 50), 1.5 * raw["p50"] + 20, pct(hop, 50) / raw["p50"]),
        ("hop p99 vs 1.5 × raw p99", pct(hop, 99), 1.5 * raw["p99"], pct(hop, 99) / raw["p99"]),
        ("hop p99 vs 1 ms", pct(hop, 99), 1000.0, pct(hop, 99) / raw["p99"]),
        ("frames/s through one hop vs 20,000", fps, 20000.0, fps / raw["msgs_per_s"]),
        ("3-node chain p99 added vs 1 ms", pct(e2e, 99) - pct(local, 99), 1000.0, pct(e2e, 99) / max(pct(local, 99), 1e-9)),
        ("hop p50 vs paced raw (same pattern)", pct(hop, 50), 1.5 * paced["p50"] + 20, pct(hop, 50) / paced["p50"]),
        ("killed node noticed (median ms) vs 100", float(np.median(killed)), 100.0, float("nan")),
    ]
    print(f"\n{'figure':<40} {'measured':>12} {'target':>12} {'ratio':>22}  met")
    for name, value, target, ratio in rows:
        ok = value >= target if "frames/s" in name else value <= target
        what = "vs raw" if "chain" not in name else "vs in-process"
        shown = f"{ratio:>14.2f} {what:<7}" if ratio == ratio else f"{'':>22}"
        print(f"{name:<40} {value:>12,.1f} {target:>12,.1f} {shown}  {'yes' if ok else 'NO'}")


if __name__ == "__main__":
    main()
