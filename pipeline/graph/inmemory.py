"""A graph given as a mapping in memory (by a test, a notebook) instead of a file: written out
as YAML text, so that it is read, and its errors located, exactly as a file would be; its numpy
arrays are then put back in place of their text."""
from __future__ import annotations

import numpy as np
import yaml

from .assembly import Assembly
from .files import IN_MEMORY
from .yamlsource import Document, Ref, Template, load_text


def read_mapping(assembly: Assembly, source: dict) -> Document:
    """The mapping as a document of the file IN_MEMORY, its YAML text kept in assembly.files."""
    text = yaml.safe_dump(_dumpable(source), sort_keys=False)
    doc = load_text(text, IN_MEMORY)
    doc.data = _restore_arrays(doc.data, source)
    assembly.files[IN_MEMORY] = text
    return doc


def _restore_arrays(loaded, original):
    """The loaded copy of an in-memory graph, with its numpy arrays put back."""
    if isinstance(original, np.ndarray):
        return original
    if isinstance(original, dict) and isinstance(loaded, dict):
        return {key: _restore_arrays(loaded.get(str(key)), item) for key, item in original.items()}
    if isinstance(original, (list, tuple)) and isinstance(loaded, list) and len(loaded) == len(original):
        return [_restore_arrays(loaded_item, item) for loaded_item, item in zip(loaded, original)]
    return loaded


def _dumpable(value):
    """A YAML-dumpable copy of an in-memory graph (arrays as placeholders, put back later)."""
    if isinstance(value, dict):
        return {str(key): _dumpable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_dumpable(item) for item in value]
    if isinstance(value, np.ndarray):
        return f"<array {value.shape}>"
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (Ref, Template)):
        return str(value)
    return value
