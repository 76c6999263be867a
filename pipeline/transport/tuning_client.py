"""`rehabflow set` and `rehabflow get` as library calls: reading the parameters in force from the
nodes of a running session, and asking the node that owns a block to change one (the nodes'
side, and how the sample of a change is chosen: pipeline/transport/tuning.py).

`set_values` first asks every node for its blocks (so an unknown block is named, with the
closest one, before anything is sent), then has each owner check its changes without taking
them (a dry run), and only when every owner would accept asks them to take them: a `set` that
names several nodes takes all its changes or none (a node could still refuse in between, if the
session ended meanwhile: it says so). Each accepted change is printed with its sample and time.
"""
from __future__ import annotations

import json
import socket
import sys

from ..errors import Diagnostic, Loc, UserError, did_you_mean, one_of
from ..graph.yamlsource import parse_value_text
from . import keys
from .observe import alive_tokens, connect, json_replies

ANSWER_TIMEOUT = 5.0       # s: how long a node may take to answer


def parse_assignment(text: str) -> tuple[str, str, object]:
    """(block, param, value) of BLOCK.PARAM=VALUE (VALUE read as YAML, as --set reads it)."""
    head, sep, value_text = text.partition("=")
    block, dot, param = head.strip().rpartition(".")
    if not (sep and dot and block and param):
        raise UserError(f"set {text!r}: expected BLOCK.PARAM=VALUE", loc=Loc("set"),
                        allowed="e.g. rehabflow set law.k1=20 (VALUE is YAML: 3, 0.5, [1, 2], text)")
    value = parse_value_text(value_text, f"set {text}")
    try:
        json.dumps(value)
    except (TypeError, ValueError):
        raise UserError(f"set {text!r}: {value_text!r} is not a parameter value", loc=Loc("set"),
                        allowed="a number, true/false, a list or a text") from None
    return block, param, value


def query_params(zenoh_session, session: str, timeout: float = 2.0) -> dict:
    """node -> its answer to a params query (its blocks' values, its pending changes)."""
    return {body.get("node", "?"): body
            for body in json_replies(zenoh_session, keys.members_key(session, "node", "params"), timeout)}


def _nodes_answering(zenoh_session, session: str) -> dict:
    nodes = query_params(zenoh_session, session)
    if nodes:
        return nodes
    if not alive_tokens(zenoh_session, session):
        raise UserError(f"session {session}: no node is alive (it has ended)", loc=Loc("--session"),
                        hint="`rehabflow status` shows what runs")
    raise UserError(f"session {session}: no node answered", loc=Loc("--session"),
                    hint="the nodes may still be starting: try again in a moment")


# ------------------------------------------------------------------------------- set
def set_values(assignments, session=None, endpoints=(), tls=None, mode="peer",
               timeout: float = ANSWER_TIMEOUT, echo=print) -> int:
    """Change parameters of a running session (`assignments`: BLOCK.PARAM=VALUE texts); prints
    each accepted change with its sample and time, raises UserError with every refusal."""
    wanted = [parse_assignment(text) for text in assignments]
    if not wanted:
        raise UserError("set: nothing to set", loc=Loc("set"), allowed="BLOCK.PARAM=VALUE …")
    zenoh_session, session_id, _ = connect(session, endpoints, mode=mode, tls=tls,
                                           note=lambda text: echo(text, file=sys.stderr))
    try:
        owners = _owners(_nodes_answering(zenoh_session, session_id), wanted, session_id)
        by_node: dict = {}
        for block, param, value in wanted:
            by_node.setdefault(owners[block], []).append((block, param, value))
        by = f"rehabflow set on {socket.gethostname()}"
        refusals = []
        for node, changes in by_node.items():      # a dry run first: all or none
            answer = _ask(zenoh_session, session_id, node, changes, by, timeout, dry_run=True)
            refusals += _refusals(answer)
        if refusals:
            raise UserError(refusals)
        answers = [_ask(zenoh_session, session_id, node, changes, by, timeout, dry_run=False)
                   for node, changes in by_node.items()]
    finally:
        zenoh_session.close()
    refusals = []
    for answer in answers:
        refusals += _refusals(answer)
        if answer.get("accepted"):
            for change in answer["changes"]:
                echo(f"{change['block']}.{change['param']} = {format_value(change['value'])} from sample "
                     f"{answer['sample']} (t = {answer['seconds']:.3f} s), node {answer['node']}")
    if refusals:
        raise UserError(refusals)
    return 0


def _owners(nodes: dict, wanted, session_id: str) -> dict:
    """block -> the node that runs it, for every block `wanted` names (UserError otherwise)."""
    owners = {block: node for node, body in nodes.items() for block in body.get("blocks", {})}
    for block, param, _ in wanted:
        if block not in owners:
            raise UserError(f"set {block}.{param}: session {session_id} has no block '{block}'", loc=Loc("set"),
                            allowed=one_of(owners), hint=did_you_mean(block, owners))
    return owners


def _ask(zenoh_session, session_id: str, node: str, changes, by: str, timeout: float, dry_run: bool) -> dict:
    """The answer of `node` to a tune query for `changes` ((block, param, value), …)."""
    payload = json.dumps({"changes": [{"block": b, "param": p, "value": v} for b, p, v in changes],
                          "by": by, "dry_run": dry_run}).encode()
    for reply in zenoh_session.get(keys.service_key(session_id, "node", node, "tune"), payload=payload,
                                   timeout=timeout):
        if reply.ok is not None:
            try:
                return json.loads(reply.ok.payload.to_bytes())
            except ValueError:
                break
    raise UserError(f"node '{node}' of session {session_id} did not answer within {timeout:g} s", loc=Loc("set"),
                    hint="is the session still running? (rehabflow status)")


def _refusals(answer: dict) -> list[Diagnostic]:
    """The diagnostics of a refusal, rebuilt as the node wrote them."""
    if answer.get("accepted"):
        return []
    return [Diagnostic(item.get("message", "refused"), Loc(item["loc"]) if item.get("loc") else None,
                       allowed=item.get("allowed"), hint=item.get("hint"))
            for item in answer.get("errors", [])] or [Diagnostic(f"node '{answer.get('node')}' refused")]


# ------------------------------------------------------------------------------- get
def get_values(target: str | None = None, session=None, endpoints=(), tls=None, mode="peer",
               as_json: bool = False, echo=print) -> int:
    """Print the parameter values in force in a running session: of every block, of one block
    (`target` BLOCK) or one parameter (BLOCK.PARAM); with the tunable ones marked and the
    changes accepted but not applied yet."""
    zenoh_session, session_id, _ = connect(session, endpoints, mode=mode, tls=tls,
                                           note=lambda text: echo(text, file=sys.stderr))
    try:
        nodes = _nodes_answering(zenoh_session, session_id)
    finally:
        zenoh_session.close()
    block, param = _target(target, nodes, session_id)
    if as_json:
        echo(json.dumps({"session": session_id, "nodes": _selected(nodes, block, param)}, indent=2))
        return 0
    if param is not None:
        node = next(body for body in nodes.values() if block in body["blocks"])
        echo(f"{block}.{param} = {_param_line(node, block, param)}")
        return 0
    echo(f"session {session_id}")
    for name, body in _selected(nodes, block, None).items():
        echo(f"node {name} ({body['state']}; in force at sample {body['sample']}, t = {body['seconds']:.3f} s)")
        for block_name, spec in body["blocks"].items():
            echo(f"  {block_name} ({spec['type']})")
            width = max((len(p) for p in spec["params"]), default=0)
            for param_name in spec["params"]:
                echo(f"    {param_name:<{width}}  {_param_line(body, block_name, param_name)}")
    return 0


def _target(target, nodes: dict, session_id: str) -> tuple[str | None, str | None]:
    """(block, param) of a `get` target, each None when not given; UserError when unknown."""
    if target is None:
        return None, None
    blocks = {block: spec for body in nodes.values() for block, spec in body["blocks"].items()}
    if target in blocks or "." not in target:       # a block (a subsystem's has a dot: left.env)
        block, param = target, None
    else:
        block, param = target.rsplit(".", 1)
    if block not in blocks:
        raise UserError(f"get {target}: session {session_id} has no block '{block}'", loc=Loc("get"),
                        allowed=one_of(blocks), hint=did_you_mean(block, blocks))
    if param is not None and param not in blocks[block]["params"]:
        names = list(blocks[block]["params"])
        raise UserError(f"get {target}: {block} ({blocks[block]['type']}) has no parameter '{param}'",
                        loc=Loc("get"), allowed=one_of(names), hint=did_you_mean(param, names))
    return block, param


def _selected(nodes: dict, block: str | None, param: str | None) -> dict:
    """The nodes' answers cut down to one block (and one parameter), when asked."""
    if block is None:
        return nodes
    out = {}
    for name, body in nodes.items():
        if block not in body["blocks"]:
            continue
        spec = dict(body["blocks"][block])
        if param is not None:
            spec["params"] = {param: spec["params"][param]}
        pending = [c for c in body["pending"] if c["block"] == block and param in (None, c["param"])]
        out[name] = {**body, "blocks": {block: spec}, "pending": pending}
    return out


def _param_line(body: dict, block: str, param: str) -> str:
    """`40 Hz  tunable  (15 from sample 1100)`: a value, its unit, whether it is tunable, and
    what is pending for it."""
    spec = body["blocks"][block]["params"][param]
    text = f"({spec['summary']})" if "summary" in spec else format_value(spec["value"])
    if spec["unit"]:
        text += f" {spec['unit']}"
    if spec["tunable"]:
        text += "  tunable"
    for change in body["pending"]:
        if change["block"] == block and change["param"] == param:
            text += f"  ({format_value(change['value'])} from sample {change['sample']})"
    return text


def format_value(value) -> str:
    """A parameter value as a user writes it (YAML-like)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {format_value(v)}" for k, v in value.items()) + "}"
    return str(value)
