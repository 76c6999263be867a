"""Live tuning over zenoh, a node's side: `rehabflow set` and `rehabflow get` reach the node that
owns a block through two queryables of that node (keys in pipeline/transport/keys.py):

- `@node/<name>/params` answers on zenoh's thread (like `status`) with the values in force of
  the node's blocks and the changes it has accepted but not applied yet;
- `@node/<name>/tune` hands each query to the node's own thread (through its inbox), which
  checks the changes asked for (pipeline/runtime/tuning.py: tunable, kind, range, the block's
  own checks, its live state), schedules them and replies: accepted at a sample, or refused
  with the reason. Several changes in one query are taken together or not at all, at one
  sample; a dry run (`"dry_run": true`) only checks them.

**Which sample.** The owner picks it: the first sample of the first window whose changes it
has not applied yet (while it computes window w, that is window w + 1). Only the owner's kernel
reads the block's parameters, so only the owner must agree, and only it knows exactly how far
it got: a sample named by the setter (or "now" by the wall clock) could be one the owner has
already passed — in a simulation a node runs up to 64 windows ahead of its readers — or make
it wait. A window's first sample is a cut every member already has (the schedule is fixed
before the run), so sequence numbers, frames and the other nodes are untouched; in a live run
the change takes effect at most one frame after the query reaches the node.

The owner announces each accepted change as a `param_change` event (sample, block, param,
value) before it replies: the collector records it as the same param_change record a
`--change` gets, and replay applies it again at that sample. The change itself is applied by
the node's loop exactly as a `--change` is (`Node.set_param` at the window's start).
"""
from __future__ import annotations

import bisect
import json

from ..errors import Diagnostic, Loc, UserError
from ..runtime.tuning import armed, check_live_changes, values_in_force
from ..validation import plain_value
from . import keys
from .event_loop import Tag

RUNNING_STATES = ("starting", "waiting", "running")


class TuningService:
    """A node's answers to `rehabflow set` and `rehabflow get` (see the module docstring); it
    reads and schedules into its NodeRunner's `pending_changes` and `open_window`."""

    def __init__(self, runner):
        self.runner = runner

    def declare(self) -> None:
        """The node's params and tune queryables (once its kernel is built)."""
        runner = self.runner
        connection, zenoh_session = runner.connection, runner.connection.zenoh_session
        params_key, tune_key = (keys.service_key(runner.session_id, "node", runner.name, what)
                                for what in ("params", "tune"))
        connection.keep(zenoh_session.declare_queryable(params_key, self._on_params_query),
                        zenoh_session.declare_queryable(tune_key, lambda query: runner.loop.post((Tag.TUNE, query))))

    def warm_up(self) -> None:
        """Check every tunable parameter of the node's blocks once with its own value, before a
        live run's clock starts: whatever a change runs for the first time (importing
        scipy.signal for a filter design takes a second) is done then, not while a frame waits."""
        node = self.runner.node
        for name, info in node.plan.model.blocks.items():
            if info.node != node.name:
                continue
            for spec in info.cls.params:
                if spec.tunable:
                    try:
                        node.check_param(name, spec.name, getattr(info.inst.p, spec.name))
                    except UserError:       # its own value: nothing to learn from a refusal
                        pass

    # ------------------------------------------------------------------ rehabflow set
    def answer(self, query) -> None:
        """A tune query, on the node's thread: check, schedule and announce, then reply."""
        runner = self.runner
        try:
            wanted, by, dry_run = _request(query)
            changes = self._accept(wanted)
        except UserError as exc:
            body = {"accepted": False, "node": runner.name, "errors": [_diagnostic_body(d) for d in exc.diagnostics]}
        else:
            if not dry_run:
                self._schedule(changes, by)
            sample = changes[0].sample
            body = {"accepted": True, "node": runner.name, "sample": sample,
                    "seconds": sample / runner.plan.model.base_rate,
                    "changes": [{"block": c.block, "param": c.param, "value": plain_value(c.value)}
                                for c in changes]}
        try:
            query.reply(query.key_expr, json.dumps(body).encode())
        except Exception as exc:      # the setter left; what was accepted stands (and is recorded)
            runner.journal.log(f"could not answer a tune query: {exc}")

    def _schedule(self, changes, by: str) -> None:
        """Into the node's pending changes (its loop applies them), announced to the session."""
        runner = self.runner
        base_rate = runner.plan.model.base_rate
        for change in changes:
            bisect.insort(runner.pending_changes, change, key=lambda c: c.sample)
            runner.connection.publish_event("param_change", sample=change.sample, block=change.block,
                                            param=change.param, value=plain_value(change.value), by=by)
            runner.journal.note(f"{change.describe()} (t = {change.sample / base_rate:.3f} s), set by {by}",
                                loud=False)

    def _accept(self, wanted) -> list:
        runner = self.runner
        where = Loc("set")
        if runner.state not in RUNNING_STATES:
            raise UserError(f"the session has ended: node '{runner.name}' {runner.state} at sample "
                            f"{runner.end_sample}", loc=where)
        if runner.control.stop_now is not None:
            raise UserError(f"the session is stopping: {runner.control.stop_now.message}", loc=where)
        windows = runner.plan.windows
        if runner.open_window >= len(windows):
            raise UserError(f"the session is ending: node '{runner.name}' is computing its last window",
                            loc=where)
        sample = windows[runner.open_window][0]
        stop_at = runner.control.stop_at
        if stop_at is not None and sample >= stop_at:
            raise UserError(f"the session stops at sample {stop_at}, before a change could take effect",
                            loc=where)
        is_armed = runner.run_context is not None and armed(runner.run_context)
        return check_live_changes(runner.node, wanted, sample, runner.pending_changes, is_armed)

    # ------------------------------------------------------------------ rehabflow get
    def _on_params_query(self, query) -> None:
        """On zenoh's thread: the values in force (a change replaces a block's instance whole,
        so reading one while the node's thread applies a change sees the old or the new)."""
        runner = self.runner
        try:
            windows = runner.plan.windows
            window = min(runner.open_window, len(windows))
            sample = windows[window][0] if window < len(windows) else runner.plan.samples
            body = {"node": runner.name, "state": runner.state, "sample": sample,
                    "seconds": sample / runner.plan.model.base_rate, "blocks": values_in_force(runner.node),
                    "pending": [{"sample": c.sample, "block": c.block, "param": c.param,
                                 "value": plain_value(c.value)} for c in list(runner.pending_changes)]}
            query.reply(query.key_expr, json.dumps(body).encode())
        except Exception as exc:       # a query must never disturb the run
            runner.journal.log(f"params query failed: {exc}")


def _request(query) -> tuple[list, str, bool]:
    """((block, param, value), …), who asks, and whether only to check (a dry run: nothing is
    taken), from a tune query's JSON payload."""
    try:
        body = json.loads(query.payload.to_bytes() if query.payload is not None else b"")
        wanted = [(item["block"], item["param"], item["value"]) for item in body["changes"]]
        by, dry_run = str(body.get("by", "?")), bool(body.get("dry_run", False))
    except (ValueError, KeyError, TypeError):
        raise UserError("a tune request that is not rehabflow JSON", loc=Loc("set")) from None
    if not wanted or not all(isinstance(block, str) and isinstance(param, str) for block, param, _ in wanted):
        raise UserError("a tune request without changes (block, param, value)", loc=Loc("set"))
    return wanted, by, dry_run


def _diagnostic_body(diagnostic: Diagnostic) -> dict:
    """A refusal's diagnostic as JSON (the setter renders it like any other error)."""
    return {"message": diagnostic.message, "loc": str(diagnostic.loc) if diagnostic.loc else None,
            "allowed": diagnostic.allowed, "hint": diagnostic.hint}
