from pipeline.block import Block, In, Out, compiled


class RateTransition(Block):
    """Moves a signal to another rate: holds when going faster, samples when going slower.

    y(k) = u(t_k)   at each tick t_k of the block's own rate (set with rate:)
    Going slower (a 2 kHz envelope into a 20 Hz law), each output sample is the input sample at
    the same instant. Going faster, the last slower sample is held (zero-order hold). This is
    Simulink's Rate Transition in single-tasking mode: no extra delay.
    """

    type = "rate_transition"
    domain = "signal"
    inputs = (In("in", dtype="any", rate="any", doc="at any rate whose ratio to rate: is whole"),)
    outputs = (Out("out", dtype="same"),)
    sample_time = "rate: (required): the rate of the output"
    transitions_rate = True

    @compiled
    def step(u, y):
        for j in range(y.size):
            y[j] = u[j]
