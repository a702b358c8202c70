"""Taichi's source positions of kernel code, formatted once per position.

When Taichi turns a kernel's Python AST into its IR it formats, for every node it visits, a
message with the node's file, line and the source lines with a caret line under the node
(`ASTTransformerContext.get_pos_info`, TextWrapper included), and attaches it to the IR as
debug information. It does so again for the same node several times (each visit, each
template instantiation): in the first step of `amr-sphere` (full) 54 700 calls for 3 500
distinct positions, 1.8 of the step's 6.8 s here. `install` puts a memo in front of it, keyed
by everything the message is made of (file, function, offsets, the node's span and kind, and
the source lines themselves), so each message is the one Taichi would format, character for
character: the debug information, the offline cache's keys and the error messages do not
change. Measured: that first step 6.8 → 5.0 s.
"""
from __future__ import annotations

#: entries kept at most (a test suite formats some tens of thousands)
MAX_ENTRIES = 500_000

_memo: dict = {}


def _key(ctx, node) -> tuple:
    kind = type(node).__name__
    last = node.end_lineno
    if kind in ("For", "While", "FunctionDef", "If"):
        # Taichi's own rule for the lines it shows of a compound statement
        last = max(node.body[0].lineno - 1, node.lineno)
    return (ctx.file, ctx.func.func.__name__, ctx.lineno_offset, ctx.indent, kind,
            node.lineno, last, node.col_offset, node.end_col_offset, node.end_lineno,
            tuple(ctx.src[node.lineno - 1:max(last, node.end_lineno or last)]))


def install() -> bool:
    """Memoise Taichi's `get_pos_info` (once; False where this Taichi has none)."""
    try:
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext
    except ImportError:
        return False
    original = ASTTransformerContext.get_pos_info
    if getattr(original, "memoised", False):
        return True

    def get_pos_info(self, node):
        try:
            key = _key(self, node)
        except (AttributeError, IndexError, TypeError):   # a node without a span
            return original(self, node)
        text = _memo.get(key)
        if text is None:
            if len(_memo) >= MAX_ENTRIES:
                _memo.clear()
            text = _memo[key] = original(self, node)
        return text

    get_pos_info.memoised = True
    get_pos_info.original = original
    ASTTransformerContext.get_pos_info = get_pos_info
    return True
