"""The README's examples of the library API ("The library API") and of writing a block run as
written: every ```python block of the API section, in order, in one namespace, from the
project's folder; and the "Writing a block" example is blocks/signal/unit_delay.py itself."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def section(title: str) -> str:
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start:end if end > 0 else len(README)]


EXAMPLES = re.findall(r"```python\n(.*?)```", section("The library API"), re.S)


def test_the_api_section_has_its_examples():
    assert len(EXAMPLES) >= 5


@pytest.fixture(scope="module")
def readme():
    """The namespace the examples run in, and how many of them have run in it (in order)."""
    return {"namespace": {}, "ran": 0}


@pytest.mark.parametrize("index", range(len(EXAMPLES)))
def test_each_api_example_runs_as_written(index, readme, monkeypatch):
    """Each example runs after those before it, as a reader runs them: in this process, whatever
    pytest-xdist gave the other workers (the fifth uses the first one's import)."""
    monkeypatch.chdir(ROOT)
    while readme["ran"] <= index:
        number = readme["ran"] + 1
        exec(compile(EXAMPLES[number - 1], f"README.md (library API example {number})", "exec"),
             readme["namespace"])
        readme["ran"] = number


def test_the_block_example_is_the_file_it_names():
    example = re.findall(r"```python\n(.*?)```", section("Writing a block"), re.S)[0]
    assert example == (ROOT / "blocks" / "signal" / "unit_delay.py").read_text(encoding="utf-8")
