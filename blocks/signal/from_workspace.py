import numpy as np

from pipeline.block import Block, Out, Param, ParamError, ParamTypeError, compiled

_ROWS = Param("data", "matrix")   # a list from a graph file is read as a matrix parameter


def samples_of(value, dtype: str) -> np.ndarray:
    """The data parameter as a C-ordered (samples × width) array of `dtype`, or a ParamError.

    Python callers may pass float, int or bool arrays: they keep their exact values (an int64
    beyond 2⁵³ is not rounded through float64), and a float array may hold NaN or ±inf (to
    test how blocks treat them); a list from a graph file may not.
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        arr = value if value.ndim != 1 else value[:, None]
        if arr.ndim != 2 or arr.size == 0:
            raise ParamError("data", f"expected samples × width, got an array of shape {value.shape}",
                             "a non-empty 1-D or 2-D array, or a list of rows of numbers")
    else:
        try:
            arr = _ROWS.coerce(value)
        except ParamTypeError as exc:
            raise ParamError("data", exc.message, "a list of rows of numbers (a flat list is one column)")
    if dtype == "int64" and arr.dtype.kind == "f" and not np.all(arr == np.round(arr)):
        raise ParamError("data", "dtype int64 needs whole numbers, but data has fractions (or NaN)",
                         "whole numbers (or dtype: float64)")
    if dtype == "bool" and arr.dtype.kind != "b" and not np.all((arr == 0) | (arr == 1)):
        raise ParamError("data", "dtype bool needs 0 or 1 in every sample", "0, 1, false or true")
    return np.ascontiguousarray(arr, dtype=dtype)


class FromWorkspace(Block):
    """Plays back a given array of samples, one row per sample (Simulink's From Workspace).

    y(k) = data[k]  for k < len(data);  afterwards the last row (hold) or zeros (zero)
    The array comes from the graph (a list of rows; a flat list is one column) or, in Python, as
    a numpy array (float, int or bool); it is how tests and notebooks feed recorded or synthetic
    signals into a graph.
    """

    type = "from_workspace"
    domain = "signal"
    params = (Param("data", "data", doc="samples × width: a list of rows, a flat list (one column), "
                    "or a numpy array"),
              Param("after_end", "choice", default="hold", choices=("hold", "zero"),
                    doc="output after the last row: hold it, or zeros"),
              Param("dtype", "choice", default="float64", choices=("float64", "int64", "bool"),
                    doc="dtype of the output signal"))
    outputs = (Out("out", doc="width: the columns of data"),)
    sample_time = "the base rate, or rate:"

    def output_widths(self, in_widths):
        return {"out": samples_of(self.p.data, self.p.dtype).shape[1]}

    def output_dtypes(self, in_dtypes):
        return {"out": self.p.dtype}

    def data(self, ctx):
        return {"samples": samples_of(self.p.data, self.p.dtype), "hold": self.p.after_end == "hold"}

    @compiled
    def step(k, samples, hold, y):
        n = samples.shape[0]
        if k < n:
            for j in range(y.size):
                y[j] = samples[k, j]
        elif hold:
            for j in range(y.size):
                y[j] = samples[n - 1, j]
        else:
            for j in range(y.size):
                y[j] = 0
