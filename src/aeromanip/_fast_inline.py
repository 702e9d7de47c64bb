"""Faster numba-IR inlining of the core's ``inline="always"`` kernels (issue 13, cold start).

Profiling a cold ``aeromanip run grab`` (cProfile, numba 0.68) showed half of its compile time
in numba's untyped inliner, not in LLVM, for two reasons:

1. **Re-deriving the callee.** ``InlineWorker.inline_function`` builds the callee's IR from its
   bytecode and runs the untyped pipeline on it (which inlines *its* kernels the same way) at
   every call site. A kernel reached along many call paths (a quaternion product under the
   attitude law under the controller update) is rebuilt once per path.
2. **Copying the callee once per block.** ``inline_ir`` deep-copies the callee's IR block by
   block, each with a fresh ``deepcopy`` memo, so the scope shared by all blocks (every
   variable of the function) is copied again for each block: quadratic in the callee's size.

This module (applied on import of :mod:`aeromanip._jit`, before anything compiles) memoises the
callee's untyped IR for the duration of one top-level compile (cleared when the outermost
``numba:compile`` event ends; numba's inliner copies it before changing it), and copies the
blocks of one IR with one memo, so their scope is copied once, as it is one object in the IR
being copied. ``inline_ir`` also makes a second deep copy, "an unmutated copy of the callee_ir
to return", which its only caller here (``InlineInlinables``) discards: for our callees that
copy is shallow (new blocks and statement lists, shared statements). All of this applies only
to callees defined in aeromanip; anything else in the process is inlined by numba's code
unchanged.

The inlined IR is the same IR, so the compiled code computes the same numbers bit for bit
(the test suite runs with it; ``bench/bench_coldstart.py --src`` compares metrics byte for byte
against a tree without it). Measured: 87 -> 46 s of CPU for a cold ``run grab``.

It touches numba internals, so it checks their shape first and does nothing (a slower cold
compile, the same results) where they differ. ``AEROMANIP_FAST_INLINE=0`` turns it off.
"""

from __future__ import annotations

import copy
import inspect
import logging
import os
from typing import Any

log = logging.getLogger("aeromanip.jit")

_OURS = "aeromanip."
_untyped_ir: dict[Any, Any] = {}  # callee function -> its untyped IR, within one top-level compile
_depth = [0]  # nesting of numba:compile events (compiles started from within compiles)
_sharing = [False]  # inside inline_ir of one of our callees
_scope_memos: dict[int, dict[int, Any]] = {}  # id(scope) -> the deepcopy memo of its blocks
_scope_copies: set[int] = set()  # ids of the scopes those copies made (alive in the memos)
applied = False


def _ours(func: Any) -> bool:
    return (getattr(func, "__module__", None) or "").startswith(_OURS)


def _expected_shape(icc: Any) -> bool:
    """Whether numba's inliner has the internals this module relies on (numba 0.60-0.68)."""
    worker = getattr(icc, "InlineWorker", None)
    if worker is None or getattr(icc, "copy", None) is not copy:
        return False
    try:
        from numba.core.untyped_passes import InlineInlinables

        f = list(inspect.signature(worker.inline_function).parameters)
        g = list(inspect.signature(worker.inline_ir).parameters)
        src = inspect.getsource(worker.inline_ir)
        caller = inspect.getsource(InlineInlinables._do_work)
    except (AttributeError, TypeError, ValueError, OSError, ImportError):
        return False
    return (
        f == ["self", "caller_ir", "block", "i", "function", "arg_typs"]
        and g[:6] == ["self", "caller_ir", "block", "i", "callee_ir", "callee_freevars"]
        and hasattr(worker, "run_untyped_passes")
        and "copy.deepcopy(the_ir.blocks[block_label])" in src
        and src.count("copy_ir(") == 3  # the definition, the working copy, the copy to return
        and "_, _, _, new_blocks" in caller  # the copy to return is discarded
    )


class _CopyModule:
    """Stands in for the ``copy`` module inside numba's inliner: a block of one of our callees
    is copied with the memo of its scope, so all blocks of one IR share one copy of it; a block
    of that copy (the copy numba returns and its caller discards) is copied shallow."""

    copy = staticmethod(copy.copy)

    @staticmethod
    def deepcopy(x: Any, memo: dict[int, Any] | None = None) -> Any:
        scope = getattr(x, "scope", None) if memo is None and _sharing[0] else None
        if scope is None:
            return copy.deepcopy(x, memo)
        if id(scope) in _scope_copies:  # a block of the working copy: numba's copy to return
            shallow = copy.copy(x)
            shallow.body = list(x.body)
            return shallow
        memo = _scope_memos.get(id(scope))
        if memo is None:
            # the memo keeps the original alive, so its id is not reused meanwhile
            memo = _scope_memos[id(scope)] = {id(_scope_memos): [scope]}
        out = copy.deepcopy(x, memo)
        _scope_copies.add(id(memo[id(scope)]))
        return out


def apply() -> bool:
    """Install both changes into numba's inliner; returns whether they are in place."""
    global applied
    if applied:
        return True
    if os.environ.get("AEROMANIP_FAST_INLINE", "1") == "0":
        return False
    try:
        from numba.core import event
        from numba.core import inline_closurecall as icc
    except ImportError:
        return False
    if not _expected_shape(icc):
        log.debug("numba's inliner is not the shape aeromanip._fast_inline expects: not applied")
        return False
    worker = icc.InlineWorker
    inline_ir = worker.inline_ir

    class _TopLevel(event.Listener):
        def on_start(self, event: Any) -> None:
            _depth[0] += 1

        def on_end(self, event: Any) -> None:
            _depth[0] -= 1
            if _depth[0] <= 0:
                _depth[0] = 0
                _untyped_ir.clear()

    def inline_function(self, caller_ir, block, i, function, arg_typs=None):  # numba's, memoised
        if _depth[0] > 0 and _ours(function):
            callee_ir = _untyped_ir.get(function)
            if callee_ir is None:
                callee_ir = _untyped_ir[function] = self.run_untyped_passes(function)
        else:
            callee_ir = self.run_untyped_passes(function)
        return self.inline_ir(caller_ir, block, i, callee_ir, function.__code__.co_freevars, arg_typs=arg_typs)

    def inline_ir_shared(self, caller_ir, block, i, callee_ir, callee_freevars, *args, **kwargs):
        func = getattr(getattr(callee_ir, "func_id", None), "func", None)
        outer = _sharing[0]
        _sharing[0] = _ours(func)
        try:
            return inline_ir(self, caller_ir, block, i, callee_ir, callee_freevars, *args, **kwargs)
        finally:
            _sharing[0] = outer
            _scope_memos.clear()
            _scope_copies.clear()

    event.register("numba:compile", _TopLevel())
    icc.copy = _CopyModule  # type: ignore[assignment]
    worker.inline_function = inline_function  # type: ignore[method-assign]
    worker.inline_ir = inline_ir_shared  # type: ignore[method-assign]
    applied = True
    return True
