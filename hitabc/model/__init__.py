"""Model phase: the program's symbol tables and graph, its semantic validation, and `check`,
the front door that loads a spec with its includes and validates it."""

from hitabc.model.loader import load_program, load_text
from hitabc.model.program import Program
from hitabc.model.validate import validate

__all__ = ["Program", "load_program", "load_text", "validate"]
