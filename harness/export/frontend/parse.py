"""Parse Modelica files with pymoca's ANTLR parser, keeping source positions.

pymoca's AST carries no line numbers. We run its parser ourselves and, after the
parse-tree walk, stamp every AST node with the ``(file, line)`` of the parse-tree
context that produced it (``node._pos``). The attribute lives in ``__dict__`` and so
survives pymoca's deep copies during flattening. The parse tree itself is handed to
the subset checker (`check.py`), which needs tokens pymoca drops (named arguments,
``inner``/``outer``, condition attributes, declaration annotations).
"""
from __future__ import annotations

import copy
from pathlib import Path

import antlr4
from pymoca import ast
from pymoca import parser as pm_parser
from pymoca.generated.ModelicaLexer import ModelicaLexer
from pymoca.generated.ModelicaParser import ModelicaParser

from .errors import ModelicaError, fail


class _SyntaxError(Exception):
    def __init__(self, line: int, column: int, msg: str):
        super().__init__(msg)
        self.line, self.column, self.msg = line, column, msg


class _ErrorListener(antlr4.error.ErrorListener.ErrorListener):
    def syntaxError(self, recognizer, offending_symbol, line, column, msg, e):  # noqa: N802
        raise _SyntaxError(line, column + 1, msg)


def _stamp_positions(listener: pm_parser.ASTListener, fname: str) -> None:
    # Dict order is insertion order: an inner context is stored before the outer ones
    # that reuse its node, so the first position seen is the most precise one.
    for ctx, node in listener.ast.items():
        start = getattr(ctx, "start", None)
        if start is None:
            continue
        nodes = node if isinstance(node, list) else [node]
        for n in nodes:
            if isinstance(n, ast.Node) and "_pos" not in n.__dict__:
                n.__dict__["_pos"] = (fname, start.line)


def _stamp_declarations(listener: pm_parser.ASTListener) -> None:
    """Keep what pymoca drops or mutates on declarations: raw dimensions, annotation text."""
    for ctx, node in listener.ast.items():
        if isinstance(ctx, (ModelicaParser.Component_declarationContext,
                            ModelicaParser.Component_declaration1Context)):
            comment = ctx.comment()
            ann = comment.annotation() if comment is not None else None
            node.__dict__["_annotation"] = ann.getText() if ann is not None else ""
    for ctx, node in listener.ast.items():
        if isinstance(node, ast.Symbol) and "_rawdims" not in node.__dict__:
            node.__dict__["_rawdims"] = copy.deepcopy(node.dimensions)


def _stamp_connectors(listener: pm_parser.ASTListener) -> None:
    # pymoca drops the input/output of 'connector RealInput = input Real;': keep it
    for ctx, node in listener.ast.items():
        if isinstance(ctx, ModelicaParser.Class_definitionContext) and \
                isinstance(node, ast.Class) and node.type == "connector":
            spec = ctx.class_specifier()
            if isinstance(spec, ModelicaParser.Class_spec_baseContext):
                node.__dict__["_causality"] = spec.base_prefix().getText()
                node.__dict__["_base"] = spec.component_reference().getText()


def _fix_prefixes(listener: pm_parser.ASTListener) -> None:
    # pymoca splits the prefix text on spaces, but ANTLR's getText() has none:
    # 'discrete output Real y' would get the single prefix 'discreteoutput'
    for ctx, node in listener.ast.items():
        if isinstance(ctx, (ModelicaParser.Component_clauseContext,
                            ModelicaParser.Component_clause1Context)) and \
                isinstance(node, ast.ComponentClause):
            words = [c.getText() for c in ctx.type_prefix().getChildren()]
            lists = [node.prefixes] + [sym.prefixes for sym in node.symbol_list]
            for lst in lists:
                lst[:] = words


def _fix_ranges(listener: pm_parser.ASTListener) -> None:
    # pymoca reads 'a:s:b' as start a, stop s, step b; Modelica means step s, stop b
    for ctx, node in listener.ast.items():
        if isinstance(ctx, ModelicaParser.Simple_expressionContext) and \
                isinstance(node, ast.Slice) and len(ctx.expr()) == 3 and \
                not node.__dict__.get("_fixed"):
            node.stop, node.step = node.step, node.stop
            node.__dict__["_fixed"] = True


def _stamp_algorithm_sections(listener: pm_parser.ASTListener) -> None:
    # Each algorithm section becomes one block: remember which section a statement is from.
    for ctx, node in listener.ast.items():
        if isinstance(ctx, ModelicaParser.Algorithm_sectionContext):
            for st in node.statements:
                st.__dict__["_section"] = (node.__dict__.get("_pos"), id(ctx))


def parse_text(text: str, fname: str, check=None):
    """Parse one file's text: (pymoca ast.Tree, ANTLR parse tree)."""
    lexer = ModelicaLexer(antlr4.InputStream(text))
    stream = antlr4.CommonTokenStream(lexer)
    parser = ModelicaParser(stream)
    listener = _ErrorListener()
    lexer.removeErrorListeners()
    lexer.addErrorListener(listener)
    parser.removeErrorListeners()
    parser.addErrorListener(listener)
    try:
        parse_tree = parser.stored_definition()
    except _SyntaxError as exc:
        fail((fname, exc.line), f"syntax error at column {exc.column}: {exc.msg}")
    if check is not None:
        # before pymoca's own walk, which can trip over constructs the checker rejects
        check(fname, parse_tree)
    ast_listener = pm_parser.ASTListener()
    try:
        antlr4.ParseTreeWalker().walk(ast_listener, parse_tree)
    except pm_parser.ModelicaSyntaxError as exc:
        line = exc.args[1][1] if len(exc.args) > 1 else None
        fail((fname, line) if line else None, f"{exc.args[0]}")
    except Exception as exc:  # pymoca's listener has no positions in its other errors
        raise ModelicaError(f"{fname}: pymoca cannot read this file: {exc}") from exc
    _stamp_positions(ast_listener, fname)
    _stamp_declarations(ast_listener)
    _stamp_algorithm_sections(ast_listener)
    _stamp_connectors(ast_listener)
    _fix_ranges(ast_listener)
    _fix_prefixes(ast_listener)
    return pm_parser.file_to_tree(ast_listener.file_node), parse_tree


def source_files(source) -> list[Path]:
    """The .mo files of a file, a list of files, or a Modelica directory package.

    In a directory, each ``package.mo`` comes before the files of its package, so that
    the package's own declarations (constants) are kept when the trees are merged.
    """
    if isinstance(source, (list, tuple)):
        out: list[Path] = []
        for s in source:
            out.extend(source_files(s))
        return out
    path = Path(source)
    if path.is_file():
        return [path]
    if path.is_dir():
        if not (path / "package.mo").is_file():
            raise ModelicaError(f"{path}: a directory package needs a package.mo file")
        files = [path / "package.mo"]
        for child in sorted(path.iterdir()):
            if child.name == "package.mo":
                continue
            if child.is_dir() and (child / "package.mo").is_file():
                files.extend(source_files(child))
            elif child.suffix == ".mo":
                files.append(child)
        return files
    raise ModelicaError(f"{path}: no such Modelica file or directory package")


def parse_sources(source, check=None):
    """Parse every file: (merged ast.Tree, [(file name, parse tree, text)]).

    ``check(file name, parse tree)`` runs on each file's parse tree first."""
    tree = ast.Tree()
    parsed = []
    for f in source_files(source):
        try:
            text = f.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ModelicaError(f"{f}: cannot read: {exc}") from exc
        file_tree, parse_tree = parse_text(text, str(f), check)
        tree.extend(file_tree)
        parsed.append((str(f), parse_tree, text))
    return tree, parsed
