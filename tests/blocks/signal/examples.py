"""Examples of every signal block, for the frame-invariance property test (tests/blocks/
test_every_block.py): EXAMPLES = {type: [example, ...]}, each example a dict of params, inputs
(port → samples × width, or 1-D), rate (base, Hz), block_rate, input_rates and samples.
Inputs come from seeded generators, so every run sees the same numbers."""
import numpy as np

N = 150


def noise(seed, width=None, n=N, scale=1.0):
    rng = np.random.default_rng(seed)
    return scale * (rng.standard_normal(n) if width is None else rng.standard_normal((n, width)))


def example(params=None, inputs=None, rate=1000.0, block_rate=None, input_rates=None, samples=N):
    return dict(params=params or {}, inputs=inputs or {}, rate=rate, block_rate=block_rate,
                input_rates=input_rates, samples=samples)


SLOW = {"block_rate": 250.0}                     # a block at a quarter of the base rate

EXAMPLES = {
    # sources
    "constant": [example({"value": [1.5, -2.0]})],
    "from_workspace": [example({"data": noise(1, 2, n=100), "after_end": "zero"}),
                       example({"data": np.arange(40) % 3 == 0, "dtype": "bool"}, **SLOW)],
    "sine_wave": [example({"amplitude": 2.0, "frequency": 13.0, "phase": 0.5, "bias": 0.1}),
                  example({"frequency": 3.0}, **SLOW)],
    "step": [example({"time": 0.0725, "initial": -1.0, "final": 2.0}),
             example({"time": 0.1}, **SLOW)],
    "ramp": [example({"slope": -3.0, "start": 0.05, "initial": 1.0})],
    "pulse_generator": [example({"amplitude": 2.0, "period": 0.011, "pulse_width": 40.0,
                                 "phase_delay": 0.013}),
                        example({"period": 0.02, "pulse_width": 50.0}, **SLOW)],
    "counter": [example({"upper_limit": 6}), example({"upper_limit": 2}, **SLOW)],
    "white_noise": [example({"mean": 0.5, "variance": 2.0, "seed": 42, "width": 3}),
                    example({"seed": 7}, **SLOW)],
    # math and logic
    "gain": [example({"gain": [1.0, -2.0, 0.5]}, {"in": noise(2, 3)}),
             example({"gain": [3.0, 4.0]}, {"in": noise(3)})],
    "sum": [example({"signs": "+-+"}, {"in1": noise(4, 2), "in2": noise(5), "in3": noise(6, 2)})],
    "product": [example({"inputs": "*/"}, {"in1": noise(7, 2), "in2": noise(8, 2) + 3.0}),
                example({"inputs": "/"}, {"in1": noise(9, 3) + 3.0})],
    "abs": [example({}, {"in": noise(10, 2)})],
    "min_max": [example({"function": "max", "inputs": 3},
                        {"in1": noise(11, 2), "in2": noise(12), "in3": noise(13, 2)}),
                example({"function": "min"}, {"in1": noise(14, 4)})],
    "compare_to_constant": [example({"operator": ">=", "constant": 0.25}, {"in": noise(15, 2)})],
    "logical_operator": [example({"operator": "XOR", "inputs": 3},
                                 {"in1": noise(16, 2) > 0, "in2": noise(17) > 0, "in3": noise(18, 2) > 0}),
                         example({"operator": "NOT", "inputs": 1}, {"in1": np.round(noise(19))}),
                         example({"operator": "AND", "inputs": 1}, {"in1": noise(20, 3) > -1})],
    # discontinuities
    "saturation": [example({"lower": [-0.5, -1.0], "upper": 0.7}, {"in": noise(21, 2)})],
    "dead_zone": [example({"start": -0.4, "end": 0.3}, {"in": noise(22)})],
    "relay": [example({"on_point": 0.5, "off_point": -0.3, "on_value": 2.0, "off_value": -1.0},
                      {"in": noise(23, 2)})],
    "switch": [example({"criteria": ">", "threshold": 0.2},
                       {"in1": noise(24, 2), "in2": noise(25, 2), "in3": noise(26)}),
               example({"criteria": "!=0"},
                       {"in1": np.arange(N), "in2": noise(27) > 0, "in3": -np.arange(N)})],
    # discrete dynamics
    "unit_delay": [example({"initial": [1.0, -1.0]}, {"in": noise(28, 2)})],
    "delay": [example({"length": 5, "initial": [0.5, -0.5]}, {"in": noise(50, 2)}),
              example({"length": 3}, {"in": noise(51)}, input_rates={"in": 250.0})],
    "discrete_integrator": [
        example({"gain": 2.0, "initial": 0.1, "method": method, "upper": 0.3, "lower": -0.2},
                {"in": noise(29, 2, scale=50.0)})
        for method in ("forward_euler", "backward_euler", "trapezoidal")],
    "discrete_transfer_fcn": [
        example({"num": [0.2, 0.3, 0.1], "den": [1.3, -0.5, 0.2]}, {"in": noise(30, 2)}),
        example({"num": [0.0, 0.5], "den": [1.0, -0.9]}, {"in": noise(31)}, input_rates={"in": 250.0})],
    "discrete_state_space": [example({"a": [[0.9, 0.2], [-0.1, 0.7]], "b": [[1.0, 0.0], [0.0, 0.5]],
                                      "c": [[1.0, -1.0]], "d": [[0.0, 0.1]], "x0": [0.5, -0.2]},
                                     {"in": noise(32, 2)})],
    "moving_average": [example({"window": 9}, {"in": noise(33, 2)}),
                       example({"window": 4}, {"in": noise(34)}, input_rates={"in": 250.0})],
    "moving_rms": [example({"window": 16}, {"in": noise(35, 2)})],
    # filters
    "butter_lowpass": [example({"cutoff": 40.0, "order": 3}, {"in": noise(36, 2)})],
    "butter_highpass": [example({"cutoff": 20.0, "order": 2}, {"in": noise(37)})],
    "butter_bandpass": [example({"low": 20.0, "high": 200.0, "order": 2}, {"in": noise(38)}),
                        example({"low": 5.0, "high": 50.0, "order": 1}, {"in": noise(39)},
                                input_rates={"in": 250.0})],
    "sos_filter": [example({"sos": [[0.2, 0.4, 0.2, 1.0, -0.5, 0.3], [1.0, -1.0, 0.0, 1.0, 0.1, 0.0]]},
                           {"in": noise(40, 2)})],
    # routing and types
    "mux": [example({"inputs": 3}, {"in1": noise(41), "in2": noise(42, 2), "in3": noise(43)})],
    "demux": [example({"outputs": [1, 3]}, {"in": noise(44, 4)}),
              example({"outputs": 2}, {"in": np.arange(2 * N).reshape(N, 2)})],
    "selector": [example({"indices": [3, 1, 3]}, {"in": noise(45, 3)})],
    "data_type_conversion": [example({"dtype": "int64", "rounding": rounding}, {"in": noise(46, 2, scale=5.0)})
                             for rounding in ("floor", "nearest", "zero")]
                            + [example({"dtype": "bool"}, {"in": np.arange(N) % 4}),
                               example({"dtype": "float64"}, {"in": noise(47) > 0})],
    "rate_transition": [example({}, {"in": noise(48, 2)}, block_rate=250.0),
                        example({}, {"in": noise(49, n=N // 4)}, block_rate=1000.0,
                                input_rates={"in": 250.0})],
    "stop_simulation": [example({}, {"in": np.arange(N) == 97})],
    "sample_hold": [example({"edge": "falling", "initial": -1.0}, {"in": noise(50, 3), "trigger": noise(51) > 0.5}),
                    example({"edge": "either"}, {"in": noise(52, n=N // 4), "trigger": np.arange(N) % 37 < 5},
                            input_rates={"in": 250.0})],
}
