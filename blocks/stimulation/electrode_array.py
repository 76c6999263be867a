import dataclasses
import math

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

from .layout import columns_param, read_layout, read_pad_set, rows_param

CURRENT = In("current", doc="stimulator channel amplitude, per channel (width: channels)", unit="mA")
SELECT = In("select", dtype="any", doc="per channel: the set to connect (1 = the first of `sets`, 0 = none)")
PADS = Out("pads", doc="current through each pad, row by row (A1, A2, …)", unit="mA")
CONNECTED = Out("connected", dtype="int64", doc="per channel: the set connected now (1-based; 0: none, or switching)")


class ElectrodeArray(Block):
    """Surface electrode array: stimulator channels routed to pad sets through the relay matrix (paper section 3.1).

    i_p(k) = Σ_c I_c(k) · g_p / Σ_{q ∈ S_c(k)} g_q   for p ∈ S_c(k),   0 for a pad no channel drives
    S_c(k): the pad set channel c is connected to; its pads are in parallel on a constant-current
    channel, so they share its current I_c in proportion to their skin–electrode conductance g_p
    (equal by default: I_c / n each). A channel is connected to at most one set at a time.
    routing fixed: channel c is always on sets[c] (connected from the start; the sets of different
    channels may not share a pad). routing select: input select_c(k) names the set (1-based; 0 or
    an index that is no set: none). When the request changes, the channel's relays open at once
    and the new set closes d = ⌈switch_time · rate⌉ samples later (break before make: meanwhile
    the channel drives no pad); a set that shares a pad with another channel's connected set
    waits until that one opens, so no pad is ever on two channels. A NaN or negative channel
    current drives nothing. Pads are numbered row by row (A1, A2, …); `pads` is for viewing the
    array and for the hand model.
    """

    type = "electrode_array"
    domain = "stimulation"
    params = (
        rows_param("rows", "ABCD", "the rows of the array (paper: A–D for the FPL array, E–H for EDC)"),
        columns_param("columns", "the columns of the array"),
        Param("sets", "data", doc="the pad sets the relay matrix can connect: a list of labels "
              "([A1, B2]) for one set, or a list of such lists"),
        Param("channels", "int", default=1, range="[1, 8]", doc="stimulator channels (width of `current`)"),
        Param("routing", "choice", default="fixed", choices=("fixed", "select"),
              doc="fixed: channel c on sets[c] throughout; select: the `select` input chooses"),
        Param("switch_time", "float", default=2e-4, unit="s", range="[0, 1]",
              doc="relay switching time (paper: Omron G3MB solid-state relays, 5 kHz: 0.2 ms)"),
        Param("conductance", "vector", default=1.0, range="(0, inf)",
              doc="relative skin–electrode conductance of each pad (one value: all equal)"),
    )
    inputs = (CURRENT,)                # (the widths follow the parameters: see ports())
    outputs = (PADS, CONNECTED)
    optional_ports = (SELECT,)
    sample_time = "inherited from the channel currents (the stimulation rate: one sample per pulse)"

    def layout(self):
        """The array's Layout: pad labels and grid positions (also for the matrix scan)."""
        return read_layout(self.p.rows, self.p.columns)

    def pad_sets(self) -> list:
        """The sets as tuples of pad indices (row by row), checked against the layout."""
        layout = self.layout()
        value = self.p.sets
        nested = isinstance(value, (list, tuple)) and value and all(isinstance(v, (list, tuple)) for v in value)
        sets = value if nested else [value]
        return [read_pad_set(layout, pads, "sets") for pads in sets]

    def ports(self):
        width = self.p.channels
        ins = [dataclasses.replace(CURRENT, width=width)]
        if self.p.routing == "select":
            ins.append(dataclasses.replace(SELECT, width=width))
        return ins, [dataclasses.replace(PADS, width=self.layout().size), dataclasses.replace(CONNECTED, width=width)]

    def output_widths(self, in_widths):
        return {"pads": self.layout().size, "connected": self.p.channels}

    def check(self, ctx):
        sets = self.pad_sets()
        size = self.layout().size
        if len(self.p.conductance) not in (1, size):
            raise ParamError("conductance", f"{len(self.p.conductance)} values for {size} pads",
                             f"one value, or {size} (one per pad, row by row)")
        if self.p.routing == "fixed":
            if len(sets) != self.p.channels:
                raise ParamError("sets", f"fixed routing puts channel c on set c, but there are "
                                 f"{len(sets)} sets for {self.p.channels} channels",
                                 f"{self.p.channels} sets (one per channel), or routing: select")
            labels = self.layout().labels
            for a in range(len(sets)):
                for b in range(a):
                    shared = sorted(set(sets[a]) & set(sets[b]))
                    if shared:
                        raise ParamError("sets", f"channels {b + 1} and {a + 1} would both drive pad "
                                         f"{labels[shared[0]]}", "sets without a pad in common")

    def data(self, ctx):
        sets = self.pad_sets()
        size = self.layout().size
        conductance = np.broadcast_to(np.asarray(self.p.conductance, dtype=np.float64), (size,))
        share = np.zeros((len(sets), size))
        for s, pads in enumerate(sets):
            total = sum(conductance[p] for p in pads)
            for p in pads:
                share[s, p] = conductance[p] / total
        delay = int(math.ceil(self.p.switch_time * ctx.fs - 1e-9)) if self.p.switch_time > 0 else 0
        return {"share": share, "delay": delay, "fixed": self.p.routing == "fixed"}

    def state(self, ctx):
        """wanted: the set each channel is asked for; closed: the set whose relays are closed
        (0: none); countdown: samples until the wanted set's relays close."""
        channels = self.p.channels
        start = np.arange(1, channels + 1, dtype=np.int64) if self.p.routing == "fixed" else np.zeros(channels, np.int64)
        return {"wanted": start.copy(), "closed": start.copy(), "countdown": np.zeros(channels, np.int64)}

    @compiled
    def step(share, delay, fixed, wanted, closed, countdown, current, select, pads, connected):
        sets = share.shape[0]
        for c in range(closed.size):
            want = c + 1 if fixed else _requested(select[c], sets)
            if want != wanted[c]:                     # the relays open now (break before make)
                wanted[c] = want
                closed[c] = 0
                countdown[c] = delay
            if closed[c] == 0 and wanted[c] != 0:
                if countdown[c] > 0:
                    countdown[c] -= 1
                elif not _shares_a_pad(share, closed, c, wanted[c]):
                    closed[c] = wanted[c]
        for p in range(pads.size):
            pads[p] = 0.0
        for c in range(closed.size):
            connected[c] = closed[c]
            amplitude = current[c]
            if closed[c] == 0 or not amplitude > 0.0:          # NaN or ≤ 0: nothing
                continue
            for p in range(pads.size):
                pads[p] += amplitude * share[closed[c] - 1, p]


@compiled_helper
def _requested(value, sets):
    """The 1-based set a select value asks for; 0 for none (0, NaN, or not a set's index)."""
    if not (value >= 1 and value <= sets):
        return 0
    return int(value)


@compiled_helper
def _shares_a_pad(share, closed, channel, wanted):
    """Whether set `wanted` has a pad in common with a set another channel has closed."""
    for other in range(closed.size):
        if other == channel or closed[other] == 0:
            continue
        for p in range(share.shape[1]):
            if share[wanted - 1, p] > 0.0 and share[closed[other] - 1, p] > 0.0:
                return True
    return False
