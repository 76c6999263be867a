"""The files a graph is read from: the graph file, its profile, its subsystem files."""
from __future__ import annotations

from pathlib import Path

from .assembly import Assembly
from .yamlsource import Document, load_file

IN_MEMORY = "<graph>"   # the file name of a graph given as a mapping, not read from a file


def is_file(path: Path) -> bool:
    """Whether path names a readable file (a name the OS refuses, too long or with a NUL
    character, names none)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def folder_of(doc: Document) -> Path:
    """The folder that the file names in doc are relative to (the working folder for a graph
    given in memory)."""
    return Path(doc.file).parent if doc.file != IN_MEMORY else Path(".")


def read_document(assembly: Assembly, path) -> Document:
    """A file as YAML with positions, its text kept in `assembly.files`. Mistakes that leave
    usable data (a duplicate key) are added to the errors; an unreadable file or a YAML syntax
    error raises a UserError."""
    doc = load_file(path, keep_going=True)
    assembly.errors.extend(doc.problems)
    assembly.files[str(path)] = Path(path).read_text(encoding="utf-8")
    return doc
