from pipeline.block import Block, In, Out, compiled


class Abs(Block):
    """Outputs the absolute value of its input, element by element (Simulink's Abs).

    y(k) = |u(k)|
    """

    type = "abs"
    domain = "signal"
    inputs = (In("in"),)
    outputs = (Out("out"),)

    @compiled
    def step(u, y):
        for j in range(y.size):
            y[j] = abs(u[j])
