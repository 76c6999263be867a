"""Graph files: reading them into a flat graph of blocks and wires.

The package: `yamlsource` (YAML with the file, line and column of every value).
"""
from .yamlsource import Ref, Template, load_file, load_text, parse_plain_scalar, parse_value_text, plain_data

__all__ = ["Ref", "Template", "load_file", "load_text", "parse_plain_scalar", "parse_value_text",
           "plain_data"]
