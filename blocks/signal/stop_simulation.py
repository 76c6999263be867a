from pipeline.block import Block, In, compiled


class StopSimulation(Block):
    """Ends the run after the first sample at which its input is nonzero (Simulink's Stop).

    stop ⇐ any(u(k) ≠ 0);   the run ends after sample k, every output up to k included
    """

    type = "stop_simulation"
    domain = "signal"
    inputs = (In("in", dtype="any"),)

    @compiled
    def step(stop, u):
        for j in range(u.size):
            if u[j] != 0:
                stop[0] = 1
