import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled

from .discrete_transfer_fcn import check_poles


class DiscreteStateSpace(Block):
    """A discrete linear state-space system (Simulink's Discrete State-Space).

    x(k+1) = A·x(k) + B·u(k),      x(0) = x0
    y(k)   = C·x(k) + D·u(k)
    A is n×n, B n×m, C p×n, D p×m: m inputs, p outputs, n states. Direct feedthrough iff D ≠ 0.
    Matrices are lists of rows; a flat list is a column ([1, 2] is 2×1), so a row vector needs
    double brackets ([[1, 2]]). d = 0 (the default) is the zero matrix of the right shape.
    Eigenvalues of A on or outside the unit circle are refused.
    """

    type = "discrete_state_space"
    domain = "signal"
    params = (Param("a", "matrix", doc="A, n×n"),
              Param("b", "matrix", doc="B, n×m"),
              Param("c", "matrix", doc="C, p×n"),
              Param("d", "matrix", default=0.0, doc="D, p×m (0: no direct feedthrough)"),
              Param("x0", "vector", default=0.0, doc="initial state: a scalar, or n values"))
    inputs = (In("in", doc="width m (columns of B); direct feedthrough iff D ≠ 0"),)
    outputs = (Out("out", doc="width p (rows of C)"),)

    def _d(self):
        d = self.p.d
        p, m = self.p.c.shape[0], self.p.b.shape[1]
        if d.shape == (1, 1) and d[0, 0] == 0.0:
            return np.zeros((p, m))
        return d

    def feedthrough(self):
        return {"in": bool(np.any(self._d() != 0.0))}

    def output_widths(self, in_widths):
        return {"out": self.p.c.shape[0]}

    def check_widths(self, in_widths):
        m, w = self.p.b.shape[1], in_widths["in"]
        if w != m:
            return [("in", f"width {w} does not fit B with {m} column(s)", f"width {m}")]
        return []

    def check(self, ctx):
        a, b, c, d = self.p.a, self.p.b, self.p.c, self._d()
        n = a.shape[0]
        shape = lambda x: f"{x.shape[0]}×{x.shape[1]}"
        if a.shape != (n, n):
            raise ParamError("a", f"A is {shape(a)}, not square", "an n×n matrix")
        if b.shape[0] != n:
            raise ParamError("b", f"B is {shape(b)} but A has {n} states", f"{n} rows (n×m)")
        if c.shape[1] != n:
            raise ParamError("c", f"C is {shape(c)} but A has {n} states",
                             f"{n} columns (p×n; a row vector is [[…]])")
        if d.shape != (c.shape[0], b.shape[1]):
            raise ParamError("d", f"D is {shape(d)} but C has {c.shape[0]} rows and B has "
                             f"{b.shape[1]} columns", f"{c.shape[0]}×{b.shape[1]} (p×m), or 0")
        if len(self.p.x0) not in (1, n):
            raise ParamError("x0", f"{len(self.p.x0)} initial states for {n} states",
                             f"one value, or {n}")
        check_poles(np.linalg.eigvals(a), "a", "eigenvalue")

    def data(self, ctx):
        d = self._d()
        return {"a": self.p.a, "b": self.p.b, "c": self.p.c, "d": d, "direct": bool(np.any(d != 0.0))}

    def state(self, ctx):
        """x: the n states (from x0); x_next: scratch for the update."""
        n = self.p.a.shape[0]
        return {"x": np.broadcast_to(self.p.x0, (n,)).astype(np.float64), "x_next": np.zeros(n)}

    @compiled
    def output(c, d, direct, x, u, y):
        for i in range(y.size):
            acc = 0.0
            for j in range(x.size):
                acc += c[i, j] * x[j]
            if direct:                  # D = 0: u(k) is not read (it may not be computed yet)
                for j in range(u.size):
                    acc += d[i, j] * u[j]
            y[i] = acc

    @compiled
    def update(a, b, x, x_next, u):
        for i in range(x.size):
            acc = 0.0
            for j in range(x.size):
                acc += a[i, j] * x[j]
            for j in range(u.size):
                acc += b[i, j] * u[j]
            x_next[i] = acc
        for i in range(x.size):
            x[i] = x_next[i]
