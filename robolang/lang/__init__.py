"""The robolang language: grammar (robolang.lark), parser → AST, program, interpreter.

``parse(text, filename) -> Program``, ``parse_line(text) -> Line``,
``Interpreter(program, machine, ...)``, ``tokenize(text)`` for highlighting.
See docs/language.md.
"""

from .ast import Line, format_expr, format_line, format_stmt
from .errors import (RUNTIME_CODES, ProgramRuntimeError, ProgramSyntaxError,
                     ProgramSyntaxErrors)
from .interpreter import (Interpreter, RunResult, TraceEvent, describe_machine_error,
                          format_number, static_problems)
from .parser import parse_line, tokenize
from .program import Program, parse

__all__ = ["parse", "parse_line", "tokenize", "Program", "Line", "Interpreter", "RunResult",
           "TraceEvent", "format_line", "format_stmt", "format_expr", "format_number",
           "ProgramSyntaxError", "ProgramSyntaxErrors", "ProgramRuntimeError",
           "RUNTIME_CODES", "static_problems", "describe_machine_error"]
