"""Live tuning inside a node: which changes a running node accepts, and the values in force.

A value tuned while a session runs (`rehabflow set`) becomes a `ParamChange`, exactly like a
`--change`: the node that owns the block applies it at the first sample of a window
(`Node.set_param`), the recording holds it as a param_change record, and replay applies it
again at the same sample. What differs is only when, and against what, it is checked — here,
when it arrives:

- only a parameter its block declares tunable (`Param.tunable`) may change while the session
  runs. A `--change` is part of the run's plan, checked before anything started, and may
  change any parameter whose new value keeps the block's ports and memory;
- the new value passes the load-time checks (kind, range, choices, the block's `check`), and
  keeps the sizes of the block's data and state;
- the block's own `check_change` sees it with the block's live state (`armed`: a stimulation
  limit may then only be narrowed).

A change is checked against the block as it will be at its sample — the value in force with
the changes due by then applied — and must leave valid every change planned after it.
"""
from __future__ import annotations

import dataclasses
import json

from ..block import ParamError, RunContext
from ..changes import ParamChange
from ..errors import Loc, UserError, did_you_mean, one_of
from ..validation import plain_value
from .node import Node

LARGEST_VALUE_SHOWN = 400      # characters of JSON: a longer value (a data table) is summarised


def armed(run: RunContext) -> bool:
    """The run's actuators may be driving the world now: a live run, not a shadow one, allowed
    to arm (arming auto, or operator once the operator said arm). A stimulator's own gate may
    still be closed: tuning errs on the safe side."""
    if not run.live or run.shadow:
        return False
    return run.arming == "auto" or (run.arming == "operator" and run.operator_armed.is_set())


def tunable_names(info) -> list[str]:
    """The parameters of a block (a model's BlockInfo) that may change while it runs."""
    return [p.name for p in info.cls.params if p.tunable]


def check_live_changes(node: Node, wanted, sample: int, pending, is_armed: bool) -> list[ParamChange]:
    """`wanted` ((block, param, value), …) as ParamChanges at base-rate `sample`, each checked
    as the module docstring says; a UserError for the first one refused (then none is taken).
    pending: the node's changes not yet applied, in the order they will be applied."""
    model = node.plan.model
    latest: dict = {}          # block -> the instance it will be at `sample`, earlier wanted changes in
    changes = []
    for block, param, value in wanted:
        info = model.blocks.get(block)
        where = Loc(f"set {block}.{param}")
        if info is None or info.node != node.name:
            raise UserError(f"block '{block}' is not in node '{node.name}'", loc=where,
                            allowed=one_of(b for b, i in model.blocks.items() if i.node == node.name))
        spec = info.cls.param(param)
        if spec is None:
            names = [p.name for p in info.cls.params]
            raise UserError(f"{block} ({info.cls.type}) has no parameter '{param}'", loc=where,
                            allowed=one_of(names), hint=did_you_mean(param, names))
        if not spec.tunable:
            tunable = tunable_names(info)
            raise UserError(f"{block}.{param} is not tunable: it cannot change while the session runs",
                            loc=where, allowed=(f"tunable parameters of {block} ({info.cls.type}): "
                                                + ", ".join(tunable)) if tunable else
                            f"{block} ({info.cls.type}) has no tunable parameter",
                            hint="a parameter that is not tunable changes with --set for the next run")
        base = latest.get(block) or _as_of(node, block, sample, pending)
        try:
            inst, _ = node.check_param(block, param, value, base=base)
        except UserError as exc:         # the load-time checks' words, placed where the user was
            raise UserError([dataclasses.replace(d, loc=where) for d in exc.diagnostics]) from None
        try:
            info.inst.check_change(param, getattr(base.p, param), getattr(inst.p, param), is_armed)
        except ParamError as exc:
            raise UserError(f"{block}.{param}: {exc.message}", loc=where, allowed=exc.allowed) from None
        latest[block] = inst
        changes.append(ParamChange(sample, block, param, value))
    for block, inst in latest.items():
        _check_later_changes(node, block, inst, sample, pending)
    return changes


def _as_of(node: Node, block: str, sample: int, pending):
    """The block's instance as it will be at `sample`: in force, with the pending changes due."""
    inst = node.plan.model.blocks[block].inst
    for change in pending:
        if change.block == block and change.sample <= sample:
            inst, _ = node.check_param(block, change.param, change.value, base=inst)
    return inst


def _check_later_changes(node: Node, block: str, inst, sample: int, pending) -> None:
    """Every change planned for the block after `sample` still applies on top of `inst`."""
    for change in pending:
        if change.block != block or change.sample <= sample:
            continue
        try:
            inst, _ = node.check_param(block, change.param, change.value, base=inst)
        except UserError as exc:
            first = exc.diagnostics[0]
            raise UserError(f"it would make the change planned at sample {change.sample} "
                            f"({change.block}.{change.param} = {change.value!r}) invalid: {first.message}",
                            loc=Loc(f"set {block}"), allowed=first.allowed) from None


def values_in_force(node: Node) -> dict:
    """block -> {"type", "params": {name: {"value" (or "summary"), "unit", "tunable",
    "allowed"}}} of every block of the node, as JSON values."""
    out = {}
    for name, info in node.plan.model.blocks.items():
        if info.node != node.name:
            continue
        params = {}
        for spec in info.cls.params:
            params[spec.name] = {**shown_value(getattr(info.inst.p, spec.name, None)), "unit": spec.unit,
                                 "tunable": spec.tunable, "allowed": spec.allowed()}
        out[name] = {"type": info.cls.type, "params": params}
    return out


def shown_value(value) -> dict:
    """{"value": the value as JSON}, or {"summary": what it is} when it is long (a data table)."""
    plain = plain_value(value)
    try:
        text = json.dumps(plain)
    except (TypeError, ValueError):
        return {"summary": f"a {type(value).__name__}"}
    if len(text) <= LARGEST_VALUE_SHOWN:
        return {"value": plain}
    size = f" of {len(plain)} items" if isinstance(plain, (list, dict)) else f" of {len(text)} characters"
    return {"summary": f"a {type(value).__name__}{size}"}
