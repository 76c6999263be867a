"""The block contract, everything a block file imports: `Block` and `IOBlock` (contract),
`Param` and `ParamError` (params), `In` and `Out` (ports), `compiled` and `compiled_helper`
(compiled). `docs` renders a block's documentation from its declaration."""
from .compiled import SPECIAL_ARGS, compiled, compiled_helper
from .contract import Block, BlockContext, IOBlock, RunContext, default_params, feedthrough_of, registry
from .params import REQUIRED, Param, ParamError, ParamTypeError
from .ports import DTYPES, In, Out, numbered_inputs, numbered_outputs, port_arg

__all__ = ["DTYPES", "REQUIRED", "SPECIAL_ARGS", "Block", "BlockContext", "IOBlock", "In", "RunContext", "Out", "Param",
           "ParamError", "ParamTypeError", "compiled", "compiled_helper", "default_params",
           "feedthrough_of", "numbered_inputs", "numbered_outputs", "port_arg", "registry"]
