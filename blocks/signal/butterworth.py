from pipeline.block import Block, In, Out, Param, ParamError, compiled

from .sos_filter import sos_cascade, sos_state


def _design(order, cutoff, btype, fs):
    from scipy.signal import butter  # imported here: scipy.signal takes ~1 s to import
    return butter(order, cutoff, btype=btype, fs=fs, output="sos")


def _below_nyquist(param, value, fs):
    if value >= fs / 2:
        raise ParamError(param, f"{value:g} Hz is at or above the Nyquist frequency {fs / 2:g} Hz "
                         f"of this block's {fs:g} Hz rate", f"0 < {param} < {fs / 2:g} Hz")


class _Butterworth(Block):
    domain = "signal"
    cache_data = True       # the design is scipy's: cached, an unchanged graph skips the import
    inputs = (In("in"),)
    outputs = (Out("out"),)
    sample_time = "inherited; the design uses the block's own rate"

    def sos(self, fs):
        raise NotImplementedError

    def data(self, ctx):
        return {"sos": self.sos(ctx.fs)}

    def state(self, ctx):
        """zi: two delays per second-order section, per element (starts at rest)."""
        return sos_state(self.sos(ctx.fs), ctx.out_widths["out"])

    @compiled
    def step(sos, zi, u, y):
        sos_cascade(sos, zi, u, y)


_ORDER = Param("order", "int", default=2, range="[1, 20]", doc="filter order N")


class ButterLowpass(_Butterworth):
    """Butterworth low-pass filter, designed with scipy.signal.butter at load time.

    H(s) of order N with cutoff f_c (−3 dB), bilinear transform at the block's rate, realised as
    second-order sections (see sos_filter); matches scipy.signal.sosfilt bit for bit.
    """

    type = "butter_lowpass"
    params = (Param("cutoff", "float", tunable=True, unit="Hz", range="(0, inf)", doc="−3 dB cutoff frequency f_c"),
              _ORDER)

    def check(self, ctx):
        _below_nyquist("cutoff", self.p.cutoff, ctx.fs)

    def sos(self, fs):
        return _design(self.p.order, self.p.cutoff, "lowpass", fs)


class ButterHighpass(_Butterworth):
    """Butterworth high-pass filter, designed with scipy.signal.butter at load time.

    Order N, −3 dB cutoff f_c, second-order sections; matches scipy.signal.sosfilt bit for bit.
    """

    type = "butter_highpass"
    params = (Param("cutoff", "float", tunable=True, unit="Hz", range="(0, inf)", doc="−3 dB cutoff frequency f_c"),
              _ORDER)

    def check(self, ctx):
        _below_nyquist("cutoff", self.p.cutoff, ctx.fs)

    def sos(self, fs):
        return _design(self.p.order, self.p.cutoff, "highpass", fs)


class ButterBandpass(_Butterworth):
    """Butterworth band-pass filter, designed with scipy.signal.butter at load time.

    Pass band [low, high] (−3 dB edges); the band-pass of order N has 2N poles. Second-order
    sections; matches scipy.signal.sosfilt bit for bit.
    """

    type = "butter_bandpass"
    params = (Param("low", "float", tunable=True, unit="Hz", range="(0, inf)", doc="lower −3 dB edge"),
              Param("high", "float", tunable=True, unit="Hz", range="(0, inf)", doc="upper −3 dB edge"),
              _ORDER)

    def check(self, ctx):
        if self.p.low >= self.p.high:
            raise ParamError("high", f"the band is empty: high {self.p.high:g} Hz ≤ low {self.p.low:g} Hz",
                             f"high > low = {self.p.low:g} Hz")
        _below_nyquist("high", self.p.high, ctx.fs)

    def sos(self, fs):
        return _design(self.p.order, [self.p.low, self.p.high], "bandpass", fs)
