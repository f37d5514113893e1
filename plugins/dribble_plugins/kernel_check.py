"""A kernel is compiled when its trainer is built, so a record that cannot compile is a config error.

A plugin's ``kernel_spec()`` record reaches the kernels through an overload of one of the episode
protocol's stubs (``dribble.protocol``). A record that no overload takes, or whose overload does
not type (a field of the wrong type), would otherwise fail in numba's typing at the first compiled
call: a long traceback in the middle of a job. :func:`entry_point` compiles the kernel, or loads it
from the cache, at once (no time is lost: the first call would do it), and on a typing error asks
each plugin's stubs alone which record it is, for a :class:`~dribble.config.ConfigError` naming
that plugin, its record and what was expected.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from numba import typeof, types
from numba.core.errors import NumbaError
from numba.core.registry import cpu_target

from dribble import protocol
from dribble.config import ConfigError

_ROW = types.float64[::1]
_RNG = typeof(np.random.default_rng(0))

# each kind's stubs and the types of the arguments the kernels pass after the record
STUBS = {
    "simulator": ((protocol.world_reset, (_RNG, _ROW)), (protocol.world_step, (_RNG, _ROW, types.int64, _ROW, _ROW))),
    "transfer": ((protocol.transfer_select,
                  (_ROW, types.int64, types.int64, types.float64, types.float64, types.boolean, _RNG)),),
    "source": ((protocol.source_speeds, (_ROW, _ROW)),),
}


def entry_point(dispatcher, args, plugins=None):
    """The compiled entry point of ``dispatcher`` for the types of ``args``, compiled or loaded now.
    ``plugins``: the plugins whose records ``args`` hold, by kind, named when one cannot compile."""
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        if sig not in dispatcher.overloads:
            dispatcher.compile(sig)
    except NumbaError:
        for kind, plugin in (plugins or {}).items():
            error = refusal(kind, plugin)
            if error is not None:
                raise error from None
        raise
    return dispatcher.overloads[sig].entry_point


def compile_episodes(run_chunk, world, world_rng, agents, plugins) -> None:
    """Compile (or load) a learner's whole-episode kernel ``run_chunk`` for these records now."""
    eps, out = np.zeros(1), np.zeros((1, protocol.N_STATS))
    entry_point(run_chunk, (world, world_rng, agents, np.random.default_rng(0), eps, eps, True, out, *protocol.buffers()),
                plugins)


def refusal(kind: str, plugin) -> ConfigError | None:
    """The error naming ``plugin`` when its record does not compile through its kind's stubs, else None."""
    record = plugin.kernel_spec()
    try:
        record_type = typeof(record)
    except ValueError:
        why = "numba cannot type it (a typing.NamedTuple of numbers, arrays and records can be)"
    else:
        why = next(filter(None, (_stub_refuses(stub, (record_type, *rest)) for stub, rest in STUBS[kind])), None)
    if why is None:
        return None
    return ConfigError(f"{kind}.name", plugin.plugin_name,
                       f"a {kind} whose kernel_spec() record compiles, but {record!r}: {why}")


def _stub_refuses(stub, arg_types) -> str | None:
    """Why the overloads of ``stub`` give no implementation for ``arg_types``; None when one does."""
    ctx = cpu_target.typing_context
    ctx.refresh()
    name = f"dribble.protocol.{stub.__name__}"
    try:
        ctx.resolve_function_type(ctx.resolve_value_type(stub), arg_types, {})
    except NumbaError as e:
        text = str(e)
        if "Rejected as the implementation raised" not in text:
            record = getattr(arg_types[0], "instance_class", arg_types[0])
            return f"no overload of {name} takes {getattr(record, '__name__', record)} records"
        calls = re.findall(r">>> (.+)", text)[1:]
        where = re.findall(r'File "([^"]+)", line (\d+)', text)
        at = f" at {calls[-1].strip()}" if calls else ""
        place = f" ({Path(where[-1][0]).name}, line {where[-1][1]})" if where else ""
        return f"its overload of {name} does not type{at}{place}"
    return None
