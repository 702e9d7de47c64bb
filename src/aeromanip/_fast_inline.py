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
   It then makes a second deep copy, "an unmutated copy of the callee_ir to return", which its
   caller (``InlineInlinables``) discards.

This module memoises the callee's untyped IR for one top-level compile (from the start to the
end of the outermost ``numba:compile`` event, or of the outermost ``InlineInlinables`` pass
where no event comes, as in numba-cuda; numba's inliner copies the IR before changing it),
copies the blocks of one IR with one memo, so their scope is copied once, as it is one object
in the IR being copied, and makes the discarded second copy shallow (new blocks and statement
lists, shared statements). All of this applies only to callees defined in aeromanip; anything
else in the process is inlined by numba's code unchanged. :func:`apply` installs it into
numba's inliner (on import of :mod:`aeromanip._jit`, before anything compiles) and
:func:`apply_cuda` into numba-cuda's copy of it (on import of :mod:`aeromanip.sim.gpu`).

The inlined IR is the same IR, so the compiled code is the same machine code
(``tests/test_fast_inline.py`` compares the assembly of a cold compile with and without it, up
to numba's function-uid counters; ``bench/bench_coldstart.py`` compares metrics byte for byte
against a tree without it). A memo hit hands numba a shallow copy with a fresh function
identity and sets the caller's flags as a rebuild would (a review found both: without the
first, two calls of a kernel in one ``prange`` body failed to compile), and the memo is keyed
on the caller's flags that shape the untyped IR. Measured (2-core machine): a cold ``aeromanip
run grab`` 95 -> 50 s of CPU (``bench/bench_coldstart.py``, side by side with the tree before),
numba-cuda's PTX of the whole loop 156 -> 90 s of wall time.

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


def _ours(func: Any) -> bool:
    return (getattr(func, "__module__", None) or "").startswith(_OURS)


def _flags_key(flags: Any) -> tuple:
    """The caller's flags that change a callee's untyped IR (rewrites and dead-branch pruning,
    parfors' comprehension inlining, loop lifting)."""
    par = getattr(flags, "auto_parallel", None)
    return (
        getattr(flags, "no_rewrites", None),
        par.encode() if par is not None and hasattr(par, "encode") else par,
        getattr(flags, "enable_looplift", None),
    )


# the two spellings of copy_ir's deep copy: numba's and numba-cuda's vendored inliner
_COPY_LINES = ("copy.deepcopy(the_ir.blocks[block_label])", "copy.deepcopy(block)")


def _expected_shape(icc: Any, untyped_passes: Any = None) -> bool:
    """Whether an inliner module (numba's ``numba.core.inline_closurecall``, numba 0.60-0.68, or
    numba-cuda's copy of it) has the internals this module relies on."""
    worker = getattr(icc, "InlineWorker", None)
    if worker is None or getattr(icc, "copy", None) is not copy:
        return False
    try:
        f = list(inspect.signature(worker.inline_function).parameters)
        g = list(inspect.signature(worker.inline_ir).parameters)
        src = inspect.getsource(worker.inline_ir)
        caller = inspect.getsource(untyped_passes.InlineInlinables._do_work)
    except (AttributeError, TypeError, ValueError, OSError):
        return False
    return (
        f == ["self", "caller_ir", "block", "i", "function", "arg_typs"]
        and g[:6] == ["self", "caller_ir", "block", "i", "callee_ir", "callee_freevars"]
        and hasattr(worker, "run_untyped_passes")
        and any(line in src for line in _COPY_LINES)
        and src.count("copy_ir(") == 3  # the definition, the working copy, the copy to return
        and "_, _, _, new_blocks" in caller  # the copy to return is discarded
        and hasattr(untyped_passes.InlineInlinables, "run_pass")
        and "state.flags.enable_ssa = enable_ssa" in inspect.getsource(worker.run_untyped_passes)
    )


class _Inliner:
    """The patch's state for one inliner module (numba's, or numba-cuda's)."""

    def __init__(self) -> None:
        self.untyped_ir: dict[Any, Any] = {}  # callee function -> its untyped IR, in one top-level compile
        self.depth = 0  # nesting of compiles and InlineInlinables passes (a callee's pipeline runs inside its caller's)
        self.sharing = False  # inside inline_ir of one of our callees
        self.scope_memos: dict[int, dict[int, Any]] = {}  # id(scope) -> the deepcopy memo of its blocks
        self.scope_copies: set[int] = set()  # ids of the scopes those copies made (alive in the memos)

    def copy_module(self) -> Any:
        """Stands in for the ``copy`` module inside the inliner: a block of one of our callees is
        copied with the memo of its scope, so all blocks of one IR share one copy of it; a block
        of that copy (the copy numba returns and its caller discards) is copied shallow."""
        state = self

        class _CopyModule:
            copy = staticmethod(copy.copy)

            @staticmethod
            def deepcopy(x: Any, memo: dict[int, Any] | None = None) -> Any:
                scope = getattr(x, "scope", None) if memo is None and state.sharing else None
                if scope is None:
                    return copy.deepcopy(x, memo)
                if id(scope) in state.scope_copies:  # a block of the working copy: the copy to return
                    shallow = copy.copy(x)
                    shallow.body = list(x.body)
                    return shallow
                memo = state.scope_memos.get(id(scope))
                if memo is None:
                    # the memo keeps the original alive, so its id is not reused meanwhile
                    memo = state.scope_memos[id(scope)] = {id(state.scope_memos): [scope]}
                out = copy.deepcopy(x, memo)
                state.scope_copies.add(id(memo[id(scope)]))
                return out

        return _CopyModule

    def enter(self) -> None:
        self.depth += 1

    def leave(self) -> None:
        self.depth -= 1
        if self.depth <= 0:
            self.depth = 0
            self.untyped_ir.clear()

    def install(self, icc: Any, untyped_passes: Any, event: Any = None) -> None:
        worker = icc.InlineWorker
        inline_ir = worker.inline_ir
        run_pass = untyped_passes.InlineInlinables.run_pass
        state = self

        def run_pass_scoped(self, st):  # the memo lives at least while the outermost inlining pass runs
            state.enter()
            try:
                return run_pass(self, st)
            finally:
                state.leave()

        if event is not None:
            # and, where numba reports compiles, for the whole top-level compile: the functions it
            # compiles on the way (the blocks a loop calls) share the kernels' IR (51 -> 41 s of a
            # cold run grab's CPU against the pass alone)
            class _TopLevel(event.Listener):
                def on_start(self, ev: Any) -> None:
                    state.enter()

                def on_end(self, ev: Any) -> None:
                    state.leave()

            event.register("numba:compile", _TopLevel())

        def inline_function(self, caller_ir, block, i, function, arg_typs=None):  # numba's, memoised
            if state.depth > 0 and _ours(function):
                key = (function, *_flags_key(self.flags))
                memo = state.untyped_ir.get(key)
                if memo is None:
                    callee_ir = state.untyped_ir[key] = self.run_untyped_passes(function)
                else:
                    # what numba's rebuild would differ in: run_untyped_passes turns the caller's
                    # flags' SSA off, and each build gets a fresh function identity, whose unique
                    # name prefixes the inlined variables (one shared name would make the second
                    # call site's variables look like SSA versions of the first's to parfors)
                    self.flags.enable_ssa = False
                    callee_ir = copy.copy(memo)
                    callee_ir.func_id = memo.func_id.derive()
            else:
                callee_ir = self.run_untyped_passes(function)
            return self.inline_ir(caller_ir, block, i, callee_ir, function.__code__.co_freevars, arg_typs=arg_typs)

        def inline_ir_shared(self, caller_ir, block, i, callee_ir, callee_freevars, *args, **kwargs):
            func = getattr(getattr(callee_ir, "func_id", None), "func", None)
            outer = state.sharing
            state.sharing = _ours(func)
            try:
                return inline_ir(self, caller_ir, block, i, callee_ir, callee_freevars, *args, **kwargs)
            finally:
                state.sharing = outer
                state.scope_memos.clear()
                state.scope_copies.clear()

        icc.copy = self.copy_module()
        worker.inline_function = inline_function
        worker.inline_ir = inline_ir_shared
        untyped_passes.InlineInlinables.run_pass = run_pass_scoped


_INSTALLED: dict[str, _Inliner] = {}  # "numba" / "numba-cuda" -> its state


def _apply(name: str, modules: Any) -> bool:
    if name in _INSTALLED:
        return True
    if os.environ.get("AEROMANIP_FAST_INLINE", "1") == "0":
        return False
    try:
        icc, untyped_passes, event = modules()
    except ImportError:
        return False
    if not _expected_shape(icc, untyped_passes):
        log.debug("%s's inliner is not the shape aeromanip._fast_inline expects: not applied", name)
        return False
    state = _INSTALLED[name] = _Inliner()
    state.install(icc, untyped_passes, event)
    return True


def _numba_modules() -> tuple[Any, Any, Any]:
    from numba.core import event, untyped_passes
    from numba.core import inline_closurecall as icc

    return icc, untyped_passes, event


def _numba_cuda_modules() -> tuple[Any, Any, Any]:
    # numba-cuda reports no compile events (its dispatcher's "numba:compile" is refused by its own
    # event module): the memo lives per inlining pass there
    from numba.cuda.core import inline_closurecall as icc
    from numba.cuda.core import untyped_passes

    return icc, untyped_passes, None


def apply() -> bool:
    """Install the changes into numba's inliner (on import of :mod:`aeromanip._jit`); returns
    whether they are in place."""
    global applied
    applied = _apply("numba", _numba_modules)
    return applied


def apply_cuda() -> bool:
    """The same for numba-cuda's own copy of the inliner (on import of :mod:`aeromanip.sim.gpu`),
    which compiles the core's functions as device functions."""
    return _apply("numba-cuda", _numba_cuda_modules)


applied = False
