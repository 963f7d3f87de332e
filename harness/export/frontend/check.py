"""The strict subset checker, run on the ANTLR parse tree of every file.

pymoca accepts these constructs but translates them wrongly or silently drops parts
of them, so they are rejected here with the file and line, before flattening.
"""
from __future__ import annotations

import antlr4
from pymoca.generated.ModelicaListener import ModelicaListener
from pymoca.generated.ModelicaParser import ModelicaParser as P

from .errors import fail

SUPPORTED_CLASSES = ("package", "model", "block", "function", "record")


def _text(ctx) -> str:
    """The source text of a parse-tree node, as written (getText drops whitespace)."""
    if ctx.stop is None or ctx.stop.stop < ctx.start.start:
        return ctx.getText()
    text = ctx.start.getInputStream().getText(ctx.start.start, ctx.stop.stop)
    text = " ".join(text.split())
    return text if len(text) <= 80 else text[:77] + "..."


def _find(ctx, kind, pred):
    """The first descendant of ``ctx`` of type ``kind`` for which ``pred`` holds."""
    stack = [ctx]
    while stack:
        node = stack.pop(0)
        if isinstance(node, kind) and pred(node):
            return node
        stack.extend(node.getChildren() if hasattr(node, "getChildren") else [])
    return None


class _Checker(ModelicaListener):
    def __init__(self, fname: str):
        self.fname = fname
        self.annotation_depth = 0

    def _fail(self, ctx, message: str):
        fail((self.fname, ctx.start.line), message)

    # annotations are free-form: nothing inside them is checked
    def enterAnnotation(self, ctx):  # noqa: N802
        self.annotation_depth += 1

    def exitAnnotation(self, ctx):  # noqa: N802
        self.annotation_depth -= 1

    def enterNamed_argument(self, ctx):  # noqa: N802
        if self.annotation_depth:
            return
        self._fail(ctx, f"named function argument '{_text(ctx)}' is not supported "
                        "(pymoca drops the name); pass every argument by position, in "
                        "the order of the function's inputs")

    def enterArgument_function(self, ctx):  # noqa: N802
        if not self.annotation_depth:
            self._fail(ctx, "function partial application ('function f(...)' as an "
                            "argument) is not supported; call functions with positional "
                            "arguments")

    def enterFunction_arguments(self, ctx):  # noqa: N802
        if not self.annotation_depth and ctx.for_indices():
            self._fail(ctx, f"array comprehension '{_text(ctx)}' is not supported; "
                            "write a for-loop or sum over an expanded array")

    def enterConnect_clause(self, ctx):  # noqa: N802
        parent = ctx.parentCtx
        while parent is not None and not isinstance(parent, (P.When_equationContext,
                                                             P.Equation_sectionContext)):
            parent = parent.parentCtx
        if isinstance(parent, P.When_equationContext) or \
                (parent is not None and parent.INITIAL() is not None):
            self._fail(ctx, "connect(...) belongs in the equation section, not in a "
                            "when-equation or 'initial equation'")

    def _check_connector(self, ctx, spec):
        """Causal short connectors only: 'connector RealInput = input Real;'."""
        flow = _find(ctx, P.Type_prefixContext,
                     lambda t: t.getText().startswith(("flow", "stream")))
        if flow is not None:
            self._fail(flow, "'flow'/'stream' variables (acausal connectors) are not "
                             "supported: the subset has causal connectors only, e.g. "
                             "'connector RealInput = input Real;' and "
                             "'connector RealOutput = output Real;'")
        if not isinstance(spec, P.Class_spec_baseContext):
            self._fail(ctx, "a connector with a body is not supported; declare causal "
                            "short connectors such as 'connector RealInput = input Real;'")
        prefix = spec.base_prefix().getText()
        base = spec.component_reference().getText()
        if prefix not in ("input", "output") or base not in ("Real", "Integer", "Boolean") \
                or spec.class_modification() is not None:
            self._fail(ctx, f"connector '{_text(ctx)}' is not supported; the subset has "
                            "'connector NAME = input Real;' / '= output Real;' (or "
                            "Integer, Boolean), without modifiers or dimensions")

    def _check_element_prefixes(self, ctx):
        text = " ".join(t.getText() for t in (ctx.REDECLARE(), ctx.INNER(), ctx.OUTER())
                        if t is not None)
        if ctx.INNER() is not None or ctx.OUTER() is not None:
            self._fail(ctx, "inner/outer components are not supported; pass the shared "
                            "value down with a modifier or an explicit equation")
        if ctx.REDECLARE() is not None:
            self._fail(ctx, f"'{text}' is not supported; use extends with modifiers")

    def enterRegular_element(self, ctx):  # noqa: N802
        self._check_element_prefixes(ctx)

    def enterReplaceable_element(self, ctx):  # noqa: N802
        self._check_element_prefixes(ctx)
        self._fail(ctx, "replaceable elements are not supported; use extends with "
                        "modifiers")

    def enterElement_redeclaration(self, ctx):  # noqa: N802
        self._fail(ctx, "redeclare is not supported; use extends with modifiers")

    def enterElement_replaceable(self, ctx):  # noqa: N802
        self._fail(ctx, "replaceable is not supported; use extends with modifiers")

    def enterCondition_attribute(self, ctx):  # noqa: N802
        self._fail(ctx, f"conditional component ('{_text(ctx)}') is not supported; "
                        "declare the component unconditionally and select its effect "
                        "with an if-expression on a parameter")

    def enterImport_clause(self, ctx):  # noqa: N802
        self._fail(ctx, "import is not supported; refer to classes and constants by "
                        "their full name (e.g. GridSync.Constants.pi)")

    def enterClass_definition(self, ctx):  # noqa: N802
        kind = ctx.class_prefixes().class_type().getText()
        spec = ctx.class_specifier()
        if kind == "type" and isinstance(spec, P.Class_spec_enumContext):
            self._fail(ctx, "enumerations are not supported; use Integer constants")
        if kind == "type" and isinstance(spec, P.Class_spec_baseContext):
            self._fail(ctx, f"type alias '{_text(ctx)}' is not supported (pymoca "
                            "drops the input/output/parameter prefixes of components "
                            "declared with it); declare 'Real v(unit=\"V\")' instead")
        if kind == "connector":
            self._check_connector(ctx, spec)
            return
        if kind not in SUPPORTED_CLASSES:
            self._fail(ctx, f"class kind '{kind}' is not supported; the subset has "
                            f"{', '.join(SUPPORTED_CLASSES)}")
        if isinstance(spec, P.Class_spec_baseContext):
            self._fail(ctx, f"short class definition '{_text(ctx)}' is not "
                            "supported; write the class out, or use extends with "
                            "modifiers")
        elif isinstance(spec, (P.Class_spec_enumContext, P.Class_spec_derContext)):
            self._fail(ctx, "enumerations and der-classes are not supported; use "
                            "Integer constants")
        elif isinstance(spec, P.Class_spec_extendsContext):
            self._fail(ctx, "'class extends' is not supported; use extends with "
                            "modifiers")

    def enterShort_class_definition(self, ctx):  # noqa: N802
        self._fail(ctx, f"short class definition '{_text(ctx)}' is not supported here")

    def enterType_prefix(self, ctx):  # noqa: N802
        text = ctx.getText()
        for word in ("flow", "stream"):
            if text.startswith(word):
                self._fail(ctx, f"'{word}' variables (acausal connectors) are not "
                                "supported: the subset has causal connectors only, e.g. "
                                "'connector RealInput = input Real;'")

    def enterComposition(self, ctx):  # noqa: N802
        for child in ctx.getChildren():
            if isinstance(child, antlr4.tree.Tree.TerminalNode) and \
                    child.getText() == "external":
                fail((self.fname, child.symbol.line),
                     "external functions are not supported; write the function body as "
                     "a Modelica algorithm")

    def enterAlgorithm_section(self, ctx):  # noqa: N802
        if ctx.INITIAL() is not None:
            self._fail(ctx, "'initial algorithm' is not supported; use 'initial "
                            "equation' with explicit assignments 'x = expr;'")

    def enterWhen_statement(self, ctx):  # noqa: N802
        # a when-statement is allowed only directly in a model's algorithm section
        parent = ctx.parentCtx
        while parent is not None and not isinstance(parent, (P.Algorithm_sectionContext,
                                                             P.When_statementContext,
                                                             P.If_statementContext,
                                                             P.For_statementContext,
                                                             P.While_statementContext)):
            parent = parent.parentCtx
        if not isinstance(parent, P.Algorithm_sectionContext):
            self._fail(ctx, "a when-statement must stand directly in an algorithm "
                            "section (not inside if, for, while or another when)")

    def enterStatement_break(self, ctx):  # noqa: N802
        self._fail(ctx, "'break' is not supported; use a while-loop condition")

    def enterStatement_return(self, ctx):  # noqa: N802
        self._fail(ctx, "'return' is not supported; use if-statements")

    def enterSubscript(self, ctx):  # noqa: N802
        if ctx.getText() == ":" and not self.annotation_depth:
            self._fail(ctx, "':' (slices and unsized dimensions) is not supported; "
                            "give sizes explicitly ('Real a[N]'), use whole arrays or "
                            "for-loops over elements")

    def enterArray_subscripts(self, ctx):  # noqa: N802
        if len(ctx.subscript()) > 1 and not self.annotation_depth:
            self._fail(ctx, f"multi-dimensional array '{_text(ctx)}' is not "
                            "supported; the subset has 1-D arrays only")

    def enterPrimary_end(self, ctx):  # noqa: N802
        self._fail(ctx, "'end' in subscripts is not supported; use the size parameter")

    def enterPrimary_expression_list(self, ctx):  # noqa: N802
        if not self.annotation_depth:
            self._fail(ctx, "matrix constructor '[...]' is not supported; use '{...}' "
                            "for 1-D arrays")

    def enterPrimary_output_expression_list(self, ctx):  # noqa: N802
        if len(ctx.output_expression_list().expression()) != 1 or \
                ctx.output_expression_list().getChildCount() != 1:
            self._fail(ctx, "tuple expressions are not supported; the outputs of a "
                            "function with several outputs are assigned by the statement "
                            "'(a, b) := f(x);' in an algorithm section")


def check_parse_tree(fname: str, parse_tree) -> None:
    antlr4.ParseTreeWalker().walk(_Checker(fname), parse_tree)
