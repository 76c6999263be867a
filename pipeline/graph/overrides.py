"""`--set` overrides: `NAME=VALUE` sets a variable (what `${NAME}` refers to), `BLOCK.PARAM=VALUE`
a block's parameter, after every file is read. `--set reach.trial_length=8`, where `reach` is a
mapping value of the profile and no block, sets a key inside that variable."""
from __future__ import annotations

import copy

from ..errors import Diagnostics, Loc, UserError, did_you_mean, one_of
from .assembly import Assembly
from .flat import Value
from .syntax import NAME
from .yamlsource import Ref, Template, parse_value_text


def parse_overrides(items) -> tuple[dict, dict]:
    """`--set` arguments: `NAME=VALUE` sets a variable, `BLOCK.PARAM=VALUE` a block parameter."""
    variables, params = {}, {}
    errors = Diagnostics()
    for item in items or ():
        _parse_override(item, variables, params, errors)
    errors.raise_if_any()
    return variables, params


def _parse_override(item: str, variables: dict, params: dict, errors: Diagnostics) -> None:
    """Read one `--set` argument into variables or params (or errors)."""
    where = Loc("--set", 0, 0)
    if "=" not in item:
        errors.add(f"--set {item!r}: expected NAME=VALUE or BLOCK.PARAM=VALUE", where)
        return
    target, text = item.split("=", 1)
    target = target.strip()
    try:
        value = parse_value_text(text, f"--set {target}")
    except UserError as exc:
        errors.add(f"--set {target}: the value {text!r} is not valid YAML "
                   f"({exc.diagnostics[0].message})", where)
        return
    if isinstance(value, (Ref, Template)):
        errors.add(f"--set {target}: a value given on the command line cannot be a ${{}} reference",
                   where)
        return
    loc = Loc(f"--set {target}={text}", 0, 0)
    if "." in target:
        params[target] = Value(value, loc)
    elif NAME.match(target):
        variables[target] = Value(value, loc)
    else:
        errors.add(f"--set {target!r}: not a variable name or BLOCK.PARAM", where)


def nested_variables(data: dict, profile_values: dict, variables: dict, overrides: dict) -> tuple:
    """(variables, overrides) with each `--set reach.trial_length=8` where `reach` is a
    (mapping) variable or profile value and no block of the graph moved from the block
    parameters to the variables: a nested variable, not a block parameter."""
    blocks = data.get("blocks") if isinstance(data.get("blocks"), dict) else {}
    variables, overrides = dict(variables), dict(overrides)
    for target in list(overrides):
        head, _, rest = target.partition(".")
        base = variables.get(head) or profile_values.get(head)
        if head in blocks or base is None or not isinstance(base.value, dict):
            continue
        value = overrides.pop(target)
        tree = copy.deepcopy(base.value)
        node = tree
        *parents, leaf = rest.split(".")
        for part in parents:
            node = node.setdefault(part, {}) if isinstance(node.get(part, {}), dict) else {}
        node[leaf] = value.value
        variables[head] = Value(tree, value.loc)
    return variables, overrides


def apply_overrides(assembly: Assembly) -> None:
    """Set each `--set BLOCK.PARAM` not taken by a subsystem instance's param."""
    for target, value in assembly.overrides.items():
        if target not in assembly.used_overrides:
            _apply_override(assembly, target, value)


def _apply_override(assembly: Assembly, target: str, value: Value) -> None:
    block_name, _, param = target.rpartition(".")
    if block_name in assembly.failed:
        return      # the block is reported already
    if block_name in assembly.subsystem_params:
        declared = assembly.subsystem_params[block_name]
        assembly.errors.add(f"--set {target}: subsystem '{block_name}' has no parameter '{param}'",
                            value.loc, block=block_name,
                            allowed=one_of(declared) if declared else "(it declares none)",
                            hint=did_you_mean(param, declared))
        return
    if block_name not in assembly.blocks:
        assembly.errors.add(f"--set {target}: no block named '{block_name}'", value.loc,
                            allowed=one_of(assembly.blocks), hint=did_you_mean(block_name, assembly.blocks))
        return
    block = assembly.blocks[block_name]
    if param == "rate":
        block.rate = value
    elif param in ("type", "doc"):
        assembly.errors.add(f"--set {target}: '{param}' cannot be overridden", value.loc)
    else:
        block.params[param] = value
        block.key_locs[param] = value.loc
