"""A block's documentation in the Simulink style, rendered from its declaration and docstring
(what `rehabflow blocks show TYPE` prints): it cannot drift from the code."""
from __future__ import annotations

import inspect
import textwrap

from .contract import Block, default_params, feedthrough_of
from .ports import In


def render_documentation(cls: type[Block]) -> str:
    doc = textwrap.dedent("\n".join((cls.__doc__ or "").strip("\n").splitlines()[1:])).strip("\n")
    lines = [f"{cls.type} ({cls.domain}) — {cls.summary()}"]
    if doc:
        lines += ["", textwrap.indent(doc, "    ")]
    example = cls(cls.type, default_params(cls)) if not any(p.required for p in cls.params) else None
    ins, outs = (example.ports() if example else (list(cls.inputs), list(cls.outputs)))
    feed = example.feedthrough() if example else feedthrough_of(cls, ins)
    lines += ["", "Ports"]
    if not ins and not outs:
        lines.append("  (none)")
    for p in ins:
        width = _width_doc(p.width)
        ft = "   feedthrough: " + ("yes" if feed.get(p.name) else "no")
        rate = "   rate: any (sampled at the block's ticks)" if p.rate == "any" else ""
        unit = f" [{p.unit}]" if p.unit else ""
        lines.append(f"  in   {p.name:<10} width {width:<12} {p.dtype:<8}{ft}{rate}")
        if p.doc:
            lines.append(f"       {p.doc}{unit}")
    for p in outs:
        width = _width_doc(p.width, output=True)
        unit = f" [{p.unit}]" if p.unit else ""
        dtype = "dtype of input" if p.dtype == "same" else p.dtype
        lines.append(f"  out  {p.name:<10} width {width:<12} {dtype}")
        if p.doc:
            lines.append(f"       {p.doc}{unit}")
    if cls.ports is not Block.ports:
        lines.append("  (the ports depend on the parameters; shown for the defaults)")
    shown = {p.name for p in ins + outs}
    absent = [f"{'in' if isinstance(p, In) else 'out'} {p.name}" for p in cls.optional_ports
              if p.name not in shown]
    if absent:
        lines.append(f"  (with other parameters also: {', '.join(absent)})")
    if example is not None and any(feed.values()) and feed != feedthrough_of(cls, ins):
        lines.append("  (feedthrough depends on the parameters; shown for the defaults)")
    lines += ["", "Parameters"]
    if not cls.params:
        lines.append("  (none)")
    for p in cls.params:
        default = "required" if p.required else _show_default(p.default)
        lines.append(f"  {p.name:<14} {p.kind:<10} default: {default}")
        lines.append(f"  {'':<14} allowed: {p.allowed()}")
        if p.tunable:
            lines.append(f"  {'':<14} tunable: may change while a session runs (rehabflow set)")
        if p.doc:
            lines += [f"  {'':<14} {line}" for line in textwrap.wrap(p.doc, 72)]
    lines += ["", f"Sample time:  {cls.sample_time}"]
    tunable = [p.name for p in cls.params if p.tunable]
    lines.append("Tunable:      " + (f"{', '.join(tunable)} (while a session runs: rehabflow set "
                                     "BLOCK.PARAM=VALUE)" if tunable else "none"))
    state_doc = inspect.getdoc(cls.state) if cls.state is not Block.state else None
    lines.append(f"States:       {state_doc.strip() if state_doc else 'none'}")
    if cls.io:
        lines.append("Functions:    Python, at the edge of its node (an I/O block), per frame")
    else:
        fns = " + ".join(cls._fn_args)
        lines.append(f"Functions:    {fns} (numba, per sample)")
    return "\n".join(lines)


def _width_doc(width, output: bool = False) -> str:
    if width is None:
        return "inherited" if output else "any"
    if isinstance(width, str):
        return f"len({width})"
    return str(width)


def _show_default(value) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show_default(v) for v in value) + "]"
    return str(value)
