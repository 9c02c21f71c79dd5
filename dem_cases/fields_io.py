"""Output of coarse-graining: FIELDS.h5 with its XDMF sidecar (the frames come from
``dem_cases.frame_sources``).

FIELDS.h5 layout (``dcw-fields`` format 1)::

    /                 attrs: format, parameters (JSON: everything needed to recompute), kernel,
                      width_m, width_convention, cutoff_m, sampling, geometry, axes_order,
                      component_basis, average, block_size, tau_int, checks (JSON), source,
                      created_utc, wall_time_s
    /coordinates/<c>  cell centres (n,) m, and <c>_edges (n+1,) m, per resolved coordinate c
    /time             (F,) s of the frames used (per-frame output: one per leading index)
    /<field>          per frame: (F, *spatial, *components); time/phase average: (*spatial, ...)
                      or (N_phase, *spatial, ...); attrs unit, components
    /<field>_error    block-average (or phase-bin) standard error, same shape, where averaged
    /phase_count      (N_phase,) frames per phase bin (phase averages)

Spatial axes are stored slowest-first as XDMF/VTK expect: a 3D grid is (n_z, n_y, n_x), a plane
``xz`` is (n_z, n_x), an r–z grid (n_z, n_r); ``axes_order`` says which. Every file is written under
a temporary name and renamed (``dem_cases.atomic``).
"""
from __future__ import annotations

import json
import time as _time
from pathlib import Path

import h5py
import numpy as np

from dem_cases.atomic import atomic_path, write_text_atomic
from dem_cases.errors import DemInputError
from dem_cases.xdmf import attribute_xml, h5_reference, hdf_item, xdmf_document

FORMAT = "dcw-fields 1"
# Uncompressed: gzip saves 3 % of these float fields and costs 1.6-3.4 s of CPU per run.
_COMP = {}


# ------------------------------------------------------------------------------------------ output
def spatial_reverse(arr, n_lead, n_spatial):
    """Reverse the spatial axes (x,y,z → z,y,x) so that the fastest varying one is x."""
    axes = list(range(arr.ndim))
    sp = axes[n_lead:n_lead + n_spatial]
    return np.ascontiguousarray(np.transpose(arr, axes[:n_lead] + sp[::-1] + axes[n_lead + n_spatial:]))


def write_fields(target, *, coords: dict, edges: dict, fields: dict, errors: dict, attrs: dict, times,
                 n_lead: int, lead_name: str | None, units: dict, components: dict, extra: dict | None = None) -> Path:
    """Write FIELDS.h5 and its XDMF sidecar atomically. ``fields`` arrays have ``n_lead`` leading
    axes (frame or phase), then the spatial axes in coordinate order, then components."""
    target = Path(target)
    names = list(coords)
    n_sp = len(names)
    with atomic_path(target, hold_stderr=True) as tmp:
        with h5py.File(tmp, "w") as h:
            for k, v in attrs.items():
                h.attrs[k] = json.dumps(v) if isinstance(v, (dict, list, tuple)) else v
            h.attrs["format"] = FORMAT
            h.attrs["axes_order"] = " ".join(([lead_name] if lead_name else []) + names[::-1])
            g = h.create_group("coordinates")
            for c in names:
                g.create_dataset(c, data=coords[c]).attrs["unit"] = "rad" if c == "theta" else "m"
                g.create_dataset(f"{c}_edges", data=edges[c]).attrs["unit"] = "m"
            h.create_dataset("time", data=np.asarray(times, dtype=float)).attrs["unit"] = "s"
            for name, arr in fields.items():
                ds = h.create_dataset(name, data=spatial_reverse(arr, n_lead, n_sp), **_COMP)
                ds.attrs["unit"] = units[name]
                ds.attrs["components"] = components.get(name, "")
                if name in errors:
                    es = h.create_dataset(f"{name}_error", data=spatial_reverse(errors[name], n_lead, n_sp), **_COMP)
                    es.attrs["unit"] = units[name]
                    es.attrs["components"] = components.get(name, "")
            for k, v in (extra or {}).items():
                h.create_dataset(k, data=v)
    lead_values = np.asarray(times, dtype=float) if lead_name == "frame" else None
    write_text_atomic(target.with_suffix(".xdmf"), xdmf_text(target, coords, fields, errors, n_lead, attrs,
                                                             lead_values, units))
    return target


def xdmf_text(h5_path, coords: dict, fields: dict, errors: dict, n_lead: int, attrs: dict,
              lead_values=None, units: dict | None = None, relative: bool = False) -> str:
    """An XDMF description of FIELDS.h5 that ParaView's default reader (Xdmf3) opens with every
    array (named ``field [unit]``): cell-centre values as the nodes of a 3D image grid whose axes
    are the physical ones.

    Every geometry is written as a ``3DCoRectMesh`` so that a coordinate keeps its axis: a profile
    along z lies along VTK z, a plane xz spans VTK x and z (VTK y is the one point 0 m), and the
    Cartesian vector and tensor components (x, y, z) are the VTK ones. Cylindrical geometries
    (radial, rz) are drawn in their meridian half-plane θ = 0: r along VTK x, the cylinder axis
    along VTK z, so that their components (r, θ, axis) are the VTK (x, y, z) components there.
    A per-frame file is a temporal collection at the frame times (a phase average: at the bin
    index), each step a hyperslab of the stored (frame, ...) datasets.
    """
    ref = h5_reference(h5_path, relative)
    units = units or {}
    names = list(coords)
    vtk_axis = {c: ("x" if c == "r" else "z") if "r" in names else c for c in names}
    along = {v: c for c, v in vtk_axis.items()}
    dims = [len(coords[along[a]]) if a in along else 1 for a in "zyx"]  # slowest first
    dims_stored = [len(coords[c]) for c in names][::-1]  # as write_fields stores them
    n_lead_len = next(iter(fields.values())).shape[0] if (n_lead and fields) else 1
    geometry = attrs.get("geometry", "")

    # the CG grids are uniform (coarse.grid: linspace edges): an image grid, because Xdmf3ReaderS
    # reads every axis of a VXVYVZ rectilinear grid as the first one
    centres = [np.asarray(coords[along[a]], dtype=float) if a in along else np.zeros(1) for a in "zyx"]
    steps = [float(c[1] - c[0]) if len(c) > 1 else 0.0 for c in centres]
    fallback = next((h for h in steps if h > 0), 1.0)
    steps = [h if h > 0 else fallback for h in steps]
    mesh = (f'<Topology TopologyType="3DCoRectMesh" Dimensions="{" ".join(map(str, dims))}"/>'
            f'<Geometry GeometryType="ORIGIN_DXDYDZ">'
            f'<DataItem Format="XML" NumberType="Float" Precision="8" Dimensions="3">{" ".join(f"{c[0]:.17g}" for c in centres)}</DataItem>'
            f'<DataItem Format="XML" NumberType="Float" Precision="8" Dimensions="3">{" ".join(f"{h:.17g}" for h in steps)}</DataItem>'
            f'</Geometry>')

    def attribute(name, field, arr, k):
        tail = list(arr.shape[n_lead + len(names):])
        stored = list(arr.shape[:n_lead]) + dims_stored + tail
        return attribute_xml(name, units.get(field, ""), int(np.prod(tail)) if tail else 1,
                             hdf_item(ref, name, stored, k if n_lead else None))

    grids = []
    for k in range(n_lead_len):
        # by name, as HDF5 lists the datasets: rewrite_sidecar then writes the very same text
        attrs_xml = "".join(attribute(n, n, fields[n], k) for n in sorted(fields))
        attrs_xml += "".join(attribute(f"{n}_error", n, errors[n], k) for n in sorted(fields) if n in errors)
        grids.append((f"{geometry} {k}", mesh + attrs_xml))
    times = None
    if n_lead:
        times = [lead_values[k] if lead_values is not None and np.isfinite(lead_values[k]) else k
                 for k in range(n_lead_len)]
    return xdmf_document("fields", grids, times)


def rewrite_sidecar(path, relative: bool = False) -> Path:
    """Write the XDMF sidecar of an existing FIELDS.h5 again (after a change of the sidecar's
    format, or after moving the pair), leaving the HDF5 file untouched; ``relative``: see
    :func:`h5_reference`. Returns the sidecar's path."""
    path = Path(path)
    with h5py.File(path, "r") as h:
        if h.attrs.get("format") != FORMAT:
            raise DemInputError(f"fields file {path}: not a {FORMAT!r} file (format = {h.attrs.get('format')!r})")
        order = str(h.attrs["axes_order"]).split()
        lead = order[0] if order and order[0] in ("frame", "phase") else None
        names = (order[1:] if lead else order)[::-1]
        coords = {c: h["coordinates"][c][()] for c in names}
        # xdmf_text reads only the shapes: the datasets themselves stand in for the arrays
        shaped = {k: h[k] for k in h if isinstance(h[k], h5py.Dataset) and "components" in h[k].attrs}
        fields = {k: v for k, v in shaped.items() if not (k.endswith("_error") and k[:-6] in shaped)}
        errors = {k[:-6]: v for k, v in shaped.items() if k not in fields}
        units = {k: str(v.attrs.get("unit", "")) for k, v in fields.items()}
        lead_values = h["time"][()] if lead == "frame" else None
        text = xdmf_text(path, coords, fields, errors, 1 if lead else 0,
                         {"geometry": h.attrs.get("geometry", "")}, lead_values, units, relative)
    sidecar = path.with_suffix(".xdmf")
    write_text_atomic(sidecar, text)
    return sidecar


def read_fields(path) -> dict:
    """A FIELDS.h5 back as {"attrs": …, "fields": {name: array as stored}, "coordinates": …, "time",
    "units": {field or "coordinates/<c>": unit}, "components": {field: component labels}}."""
    path = Path(path)
    if not path.exists():
        raise DemInputError(f"fields file {path}: not found")
    try:
        h = h5py.File(path, "r")
    except OSError as exc:
        raise DemInputError(f"fields file {path}: not an HDF5 file ({exc})") from None
    with h:
        if h.attrs.get("format") != FORMAT:
            raise DemInputError(f"fields file {path}: not a {FORMAT!r} file (format = {h.attrs.get('format')!r})")
        # Imported here on purpose: the store module pulls in the scenes and scipy.spatial, which
        # writing and reading field files never need (start-up time of dcw cg).
        from dem_cases.store import decode_attrs

        attrs = decode_attrs(h.attrs)
        fields = {k: h[k][()] for k in h if isinstance(h[k], h5py.Dataset) and k not in ("time", "phase_count")}
        coords = {k: h["coordinates"][k][()] for k in h["coordinates"]}
        shaped = {k: h[k] for k in fields if "components" in h[k].attrs}
        units = {k: str(d.attrs["unit"]) for k, d in shaped.items() if "unit" in d.attrs}
        units.update({f"coordinates/{k}": str(h["coordinates"][k].attrs.get("unit", "m")) for k in h["coordinates"]})
        return {"attrs": attrs, "fields": fields, "coordinates": coords, "time": h["time"][()], "units": units,
                "components": {k: str(d.attrs["components"]) for k, d in shaped.items()}}


def now_utc() -> str:
    return _time.strftime("%Y-%m-%dT%H:%M:%SZ", _time.gmtime())
