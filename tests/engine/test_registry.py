"""The block registry: every block module of the library registers its types, by domain, once."""
import importlib
import pkgutil

import pytest

import blocks
from pipeline.block import Block, In, Out, compiled
from pipeline.registry import by_domain, load_library


def test_every_block_class_in_the_library_is_registered_under_its_type():
    types = load_library()
    found = {}
    for module in pkgutil.walk_packages(blocks.__path__, prefix="blocks."):
        for value in vars(importlib.import_module(module.name)).values():
            # (a class that runs one backend of a type, `implements`, is not registered itself)
            if isinstance(value, type) and issubclass(value, Block) and value.__dict__.get("type") \
                    and value.implements is None:
                found[value.type] = value
    assert found and all(types[name] is cls for name, cls in found.items())


def test_types_by_domain_are_sorted_and_complete():
    groups = by_domain()
    assert list(groups) == sorted(groups)
    assert {"signal", "emg", "stimulation", "control", "plant", "io"} <= set(groups)
    for classes in groups.values():
        assert [c.type for c in classes] == sorted(c.type for c in classes)
    assert sum(len(c) for c in groups.values()) == len(load_library())


def test_a_type_defined_twice_in_two_modules_is_refused():
    load_library()
    with pytest.raises(TypeError, match="block type gain is defined twice"):
        type("Gain2", (Block,), {"__doc__": "Another gain.", "__module__": "elsewhere", "type": "gain",
                                 "domain": "signal", "inputs": (In("in"),), "outputs": (Out("out"),),
                                 "step": compiled(lambda u, y: None)})
    assert load_library()["gain"].__module__ == "blocks.signal.gain"


def test_a_block_needs_a_docstring_and_a_domain():
    with pytest.raises(TypeError, match="it needs a domain and a docstring"):
        type("NoDoc", (Block,), {"__module__": "elsewhere", "type": "scratch_nodoc", "domain": "",
                                 "step": compiled(lambda u, y: None)})
    assert "scratch_nodoc" not in load_library()
