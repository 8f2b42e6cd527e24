"""Model phase: the program's symbol tables and graph, and its semantic validation."""

from .loader import load_program, load_text
from .program import AGGREGATORS, Program
from .validate import START, validate

__all__ = ["AGGREGATORS", "START", "Program", "load_program", "load_text", "validate"]
