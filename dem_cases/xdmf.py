"""XDMF sidecars for ParaView: the pieces every sidecar of the workbench is written with (the fields'
``dem_cases.fields_io.xdmf_text``, the run store's particles and contacts ``dem_cases.store.sidecar_text``).

A sidecar describes datasets of one HDF5 file for ParaView's default XDMF reader (Xdmf3ReaderS):
uniform grids, a time series as a temporal collection, arrays named with their units.
"""
from __future__ import annotations

# html's escape, not xml.sax.saxutils' (the same entities, but that module imports urllib, http
# and ssl: ~50 ms of every `dcw cg`)
from html import escape
from pathlib import Path

import numpy as np


def h5_reference(path, relative: bool = False) -> str:
    """How a sidecar names its HDF5 file: by its absolute path. ParaView's XDMF reader (Xdmf3) reads
    a relative name relative to the sidecar's path as it was given, and a sidecar opened by its bare
    name (``OpenDataFile("f.xdmf")``) would look for ``f.xdmff.h5``; an absolute name is read however
    the sidecar is opened. A moved pair needs its sidecar written again
    (``dem_cases.fields_io.rewrite_sidecar``, ``dem_cases.store.write_sidecar``). ``relative``: the
    bare file name instead (the committed reference sidecars, which move with their checkout)."""
    return escape(Path(path).name if relative else str(Path(path).resolve()), quote=False)


def hdf_item(ref: str, dataset: str, shape, k: int | tuple | None = None, number: str = "Float",
             precision: int = 8) -> str:
    """An HDF5 DataItem of ``dataset`` (stored with ``shape``) in the file ``ref``; with ``k`` only the
    slice ``[k]`` of its leading axis (``k = (a, b)``: the rows ``[a:b]``), in Xdmf3's own hyperslab
    syntax (path|start:stride:count:dataspace; the XDMF 2 HyperSlab item is not read by Xdmf3ReaderS)."""
    shape = [int(n) for n in shape]
    head = f'<DataItem Format="HDF" NumberType="{number}" Precision="{precision}" Dimensions='
    if k is None:
        return f'{head}"{" ".join(map(str, shape))}">{ref}:/{dataset}</DataItem>'
    start, stop = (k, k + 1) if np.ndim(k) == 0 else k
    count = [int(stop) - int(start)] + shape[1:]
    sel = ":".join(" ".join(map(str, v)) for v in ([int(start)] + [0] * (len(shape) - 1), [1] * len(shape), count,
                                                   shape))
    return f'{head}"{" ".join(map(str, count))}">{ref}:/{dataset}|{sel}</DataItem>'


def attribute_xml(name: str, unit: str, n_comp: int, item: str, center: str = "Node") -> str:
    """An XDMF Attribute named with its unit, ``name [unit]``, as ParaView lists and labels it."""
    kind = {1: "Scalar", 3: "Vector", 9: "Tensor"}.get(n_comp, "Matrix")
    label = f"{name} [{unit}]" if unit else name
    name_xml = escape(label, quote=False).replace('"', "&quot;")
    return f'<Attribute Name="{name_xml}" AttributeType="{kind}" Center="{center}">{item}</Attribute>'


def xdmf_document(what: str, grids: list[tuple[str, str]], times=None) -> str:
    """The XDMF file of ``grids`` ((name, content) of uniform grids): the one grid, or (``times``
    given) a temporal collection of them at ``times``.

    In pvpython a series is read at a time: ``reader.UpdatePipeline(reader.TimestepValues[0])``
    (the GUI and a render view pass one); Xdmf3ReaderS asked for no time reads every step at once
    and shows none."""
    def grid(name, content, t=None):
        time = "" if t is None else f'<Time Value="{t:.17g}"/>'
        return f'<Grid Name="{escape(name, quote=False)}" GridType="Uniform">{time}{content}</Grid>'
    if times is None:
        body = grid(*grids[0])
    else:
        steps = "".join(grid(name, content, t) for (name, content), t in zip(grids, times))
        body = f'<Grid Name="{what}" GridType="Collection" CollectionType="Temporal">{steps}</Grid>'
    return ('<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n'
            f'<!-- {SIDECAR_MARK}: {what} -->\n<Xdmf Version="3.0"><Domain>' + body + "</Domain></Xdmf>\n")


#: In every sidecar's head: how ``dem_cases.atomic`` recognises a sidecar of ours.
SIDECAR_MARK = "dcw-fields sidecar"
