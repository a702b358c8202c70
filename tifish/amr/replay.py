"""A fixed sequence of kernel launches, recorded once and replayed as a Taichi compute graph.

The composite solver's V-cycle is about a hundred launches of small kernels per cycle. From
Python each launch costs its argument checks and packing: 91 µs for a 1 000-item kernel with
two ndarrays here (Taichi 1.7.4, x64), more with the ten to twenty arrays of a ghost fill, so
on hierarchies of ~10⁵ cells the launches cost as much as the arithmetic. Replayed from a
compiled `ti.graph`, the same launch costs 10 µs, and the kernels, their order and their
arguments are unchanged, so the results are bitwise those of the direct launches.

Use: pass a `Launches` as the ``launch`` callable of code that would otherwise call
``kernel(*args)``; every ndarray becomes a graph argument named after the array (the same
array twice is one argument), every scalar one with its recorded value. ``inputs`` names
arrays that differ from run to run (a V-cycle's right-hand side and result): `run` takes
replacements for them (names the sequence never used are ignored); a `Scalar` recorded in
place of a number is an input given by name at every run. A sequence must not branch on
data: it is replayed as recorded.
"""
from __future__ import annotations

import taichi as ti


def _dispatch(builder, kernel, sym: list, compiled: dict, signature: tuple) -> None:
    """``builder.dispatch(kernel, *sym)``, finding the compiled kernel once per signature:
    Taichi's own dispatch builds dummy ndarrays for every dispatch to look it up (0.45 s of
    a regrid's 134 dispatches at ℓ/128), most of them repeats of a few signatures."""
    from taichi.graph import _graph

    inner = getattr(builder, "_graph_builder", None)
    if inner is None or not hasattr(_graph, "gen_cpp_kernel"):      # another Taichi
        builder.dispatch(kernel, *sym)
        return
    if signature not in compiled:
        compiled[signature] = _graph.gen_cpp_kernel(kernel, sym)
    inner.dispatch(compiled[signature], _graph.flatten_args(sym))


#: compiled graphs by structure (`Launches.compile`), per Taichi program: the current one's
#: last. Earlier programs' graphs (a `tifish.init` with other arguments resets Taichi) are
#: kept, never freed: freeing a graph after its program was reset crashes the process (a
#: segmentation fault in tests/test_threads.py after tests/test_amr_flow.py); a few
#: hundred small objects per reset
_graphs: list[tuple[object, dict]] = []


def _program_graphs() -> dict:
    prog = ti.lang.impl.get_runtime().prog
    if not _graphs or _graphs[-1][0] is not prog:
        _graphs.append((prog, {}))
    return _graphs[-1][1]


class Scalar:
    """A scalar argument given at each run (by name), not fixed when recorded."""

    def __init__(self, name: str):
        self.name = name


def direct(kernel, *args) -> None:
    """Launch now (the ``launch`` callable when nothing is recorded)."""
    kernel(*args)


class Launches:
    """Recorded launches (module docstring); ``inputs``: {name: ndarray} replaceable at run."""

    def __init__(self, inputs: dict | None = None):
        self.calls: list = []
        self._names: dict[int, str] = {}
        self._arrays: dict[str, object] = {}
        for name, arr in (inputs or {}).items():
            self._names[id(arr)] = name
            self._arrays[name] = arr
        self.inputs = set(self._names.values())
        self.graph = None
        self._values: dict = {}

    def __call__(self, kernel, *args) -> None:
        if self.graph is not None:
            raise RuntimeError("a compiled launch sequence is replayed, not extended")
        self.calls.append((kernel, args))

    def _array_arg(self, arr, syms: dict):
        key = id(arr)
        if key not in self._names:
            self._names[key] = f"a{len(self._names)}"
            self._arrays[self._names[key]] = arr
        name = self._names[key]
        if name not in syms:
            syms[name] = ti.graph.Arg(ti.graph.ArgKind.NDARRAY, name, dtype=arr.dtype,
                                      ndim=len(arr.shape))
        return syms[name]

    def compile(self) -> "Launches":
        """Build the graph (the kernels compile as for a direct launch, once per type). A
        graph of the same structure compiled before (the same kernels in the same order on
        arguments of the same names, kinds and types: a regrid's new hierarchy of the same
        shape, the two history slots of the momentum step) is taken instead: every argument
        is given by name at each run, so only the values differ."""
        default_fp = ti.lang.impl.get_runtime().default_fp
        syms: dict = {}
        dispatches, structure = [], []
        for kernel, args in self.calls:
            params = kernel._primal.arguments
            sym, signature, named = [], [kernel], []
            for p, a in zip(params, args):
                if isinstance(a, ti.Ndarray):
                    sym.append(self._array_arg(a, syms))
                    signature.append((a.dtype, len(a.shape)))
                    named.append((sym[-1].name, a.dtype, len(a.shape)))
                    continue
                dtype = default_fp if p.annotation is float else p.annotation
                if isinstance(a, Scalar):           # an input of each run
                    if a.name not in syms:
                        syms[a.name] = ti.graph.Arg(ti.graph.ArgKind.SCALAR, a.name,
                                                    dtype=dtype)
                    self.inputs.add(a.name)
                    sym.append(syms[a.name])
                else:
                    name = f"s{len(self._values)}"
                    self._values[name] = a
                    sym.append(ti.graph.Arg(ti.graph.ArgKind.SCALAR, name, dtype=dtype))
                signature.append(dtype)
                named.append((sym[-1].name, dtype))
            dispatches.append((kernel, sym, tuple(signature)))
            structure.append((id(kernel), tuple(named)))
        self.inputs &= set(syms)
        # the inputs are given at every run: the arrays they were recorded with are not kept
        self._values.update({k: v for k, v in self._arrays.items()
                             if k in syms and k not in self.inputs})
        self._arrays = {}
        self.calls = []                 # the graph holds what it needs
        graphs = _program_graphs()
        key = (tuple(structure), tuple(sorted(self.inputs)))
        self.graph = graphs.get(key)
        if self.graph is None:
            builder = ti.graph.GraphBuilder()
            compiled: dict = {}
            for kernel, sym, signature in dispatches:
                _dispatch(builder, kernel, sym, compiled, signature)
            self.graph = graphs[key] = builder.compile()
        return self

    def run(self, **inputs) -> None:
        """Replay, with ``inputs`` (name: ndarray of the recorded one's type and shape, or
        the value of a `Scalar`) in place of the recorded input arrays."""
        if self.graph is None:
            self.compile()
        values = dict(self._values)
        values.update({k: v for k, v in inputs.items() if k in self.inputs})
        self.graph.run(values)


def replayed(cache: dict, key, body, owner, scalars: dict | None = None,
             vectors: dict | None = None, new_vector=None) -> None:
    """``body(owner, launch, **scalars, **vectors)`` from the graph ``cache[key]``, recorded
    and compiled at the first call. scalars: name → number (graph inputs); vectors: name →
    list of arrays (graph inputs ``{name}{index}``), recorded on distinct placeholders from
    ``new_vector()`` so that a vector passed twice stays two inputs (the graph keeps none)."""
    scalars, vectors = scalars or {}, vectors or {}
    if key not in cache:
        ph = {k: new_vector() for k in vectors}
        rec = Launches({f"{k}{l}": a for k, vec in ph.items() for l, a in enumerate(vec)})
        body(owner, rec, **{k: Scalar(k) for k in scalars}, **ph)
        cache[key] = rec.compile()
    cache[key].run(**scalars, **{f"{k}{l}": a for k, vec in vectors.items()
                                 for l, a in enumerate(vec)})
