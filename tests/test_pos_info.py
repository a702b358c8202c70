"""The memo of Taichi's source positions (tifish.kernels.pos_info) gives Taichi's own text for
every node of a real kernel source, and follows a source that changed."""
import ast
import inspect
from types import SimpleNamespace

import pytest

pytest.importorskip("taichi")


def _contexts():
    from tifish.kernels import amr_flow

    src = inspect.getsource(amr_flow).splitlines()
    tree = ast.parse("\n".join(src))
    fn = SimpleNamespace(func=SimpleNamespace(__name__="momentum_rhs"))
    ctx = SimpleNamespace(file=amr_flow.__file__, func=fn, lineno_offset=0, indent=0, src=src)
    nodes = [n for n in ast.walk(tree) if isinstance(n, (ast.stmt, ast.expr))]
    return ctx, nodes


def test_the_memo_gives_taichis_text_for_every_node():
    from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

    from tifish.kernels import pos_info

    assert pos_info.install()
    memoised = ASTTransformerContext.get_pos_info
    original = memoised.original
    ctx, nodes = _contexts()
    assert len(nodes) > 500
    for _ in range(2):                     # formatted, then from the memo
        for node in nodes:
            assert memoised(ctx, node) == original(ctx, node)
    assert len(pos_info._memo) >= len({pos_info._key(ctx, n) for n in nodes}) > 500


def test_a_changed_source_line_is_formatted_again():
    from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

    from tifish.kernels import pos_info

    pos_info.install()
    memoised = ASTTransformerContext.get_pos_info
    ctx, nodes = _contexts()
    node = next(n for n in nodes if isinstance(n, ast.Assign))
    before = memoised(ctx, node)
    ctx.src = list(ctx.src)
    ctx.src[node.lineno - 1] = ctx.src[node.lineno - 1] + "  # edited"
    after = memoised(ctx, node)
    assert after != before and after == memoised.original(ctx, node)
