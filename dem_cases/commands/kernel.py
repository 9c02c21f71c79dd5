"""`dcw kernel`: nu and lambda of (27) for a material's contact law, two independent ways."""
from __future__ import annotations

import json

from continuum.kernel import KernelReport, kernel_report
from dem_cases.contact_table import read_contact_table
from dem_cases.errors import DemInputError
from dem_cases.scenes.base import resolve_material

NAME = "kernel"
HELP = "nu and lambda of (27) from the paper's kernel integrals (closed form and direct cubature)"
DESCRIPTION = """\
Computes the coefficients nu (of Lap v) and lambda (of grad div v) of the paper's model (27) for
the contact law of MATERIAL (a TOML file, or the name of a shipped one: paper, glass, ...), in
m^2/s, two independent ways:

  closed form  the formulas printed under (27), with eta s^2 = c_n (normal dashpot) and psi = c_t
               (tangential dashpot) of the LIGGGHTS law; also the consistent closed form
  cubature     a direct numerical cubature of the kernel integral of (26) with m = 2 over the
               ball |y| <= d, applied to quadratic velocity fields; error estimate by refinement

and says whether the printed closed forms hold. The cubature is what the workbench uses downstream.
Normalisation: kappa = n/m (1/(kg m^3)), n = packing_fraction / (pi d^3/6), g = 1 (the paper's
uniform assumption). --contacts adds nu, lambda from a measured contact table (see README).
--planar gives the 2D counterparts for a monolayer (areal number density, 1/(kg m^2))."""


def add_arguments(parser):
    parser.add_argument("materials", nargs="+", metavar="MATERIAL",
                        help="material file(s) (TOML, SI units) or shipped names (paper, glass, ...)")
    parser.add_argument("--contacts", metavar="TABLE.csv",
                        help="measured contact table (from `dcw cg ... --contact-table`); one material only")
    parser.add_argument("--planar", action="store_true", help="2D kernel for a monolayer (discs or one layer of spheres)")
    parser.add_argument("--json", action="store_true", help="print JSON (one object per material; a list for several)")


def run(args) -> int:
    if args.contacts and len(args.materials) > 1:
        raise DemInputError("--contacts: give exactly one material with a contact table")
    table = read_contact_table(args.contacts) if args.contacts else None
    dimension = 2 if args.planar else 3
    reports = [kernel_report(resolve_material(name), dimension, table) for name in args.materials]
    if args.json:
        payload = [r.to_json() for r in reports]
        print(json.dumps(payload[0] if len(payload) == 1 else payload, indent=2))
    else:
        print("\n\n".join(format_report(r) for r in reports))
    return 0


def format_report(r: KernelReport) -> str:
    """A readable table with units."""
    unit_n = "1/m^3" if r.dimension == 3 else "1/m^2"
    unit_k = "1/(kg m^3)" if r.dimension == 3 else "1/(kg m^2)"
    rows = [f"{r.material}: {r.law}, {r.dimension}D kernel"
            + ("" if r.in_paper_family else "  [not a member of the paper's family (3)-(13)]"),
            f"  number density n          {r.number_density:12.4e} {unit_n}",
            f"  kappa = n/m               {r.kappa:12.4e} {unit_k}",
            f"  {'':26s}{'nu (m^2/s)':>12s} {'lambda (m^2/s)':>15s}"]
    if r.printed is not None:
        rows.append(f"  {'closed form, as printed':26s}{r.printed.nu:12.5e} {r.printed.lam:15.5e}")
    rows.append(f"  {'closed form, consistent':26s}{r.consistent.nu:12.5e} {r.consistent.lam:15.5e}")
    rows.append(f"  {'cubature (used)':26s}{r.cubature.nu:12.5e} {r.cubature.lam:15.5e}"
                f"   +- {r.cubature.error_estimate:.1e}")
    if r.measured is not None:
        rows.append(f"  {'measured contacts':26s}{r.measured.nu:12.5e} {r.measured.lam:15.5e}   {r.measured.method}")
    rows.append(f"  closed forms hold: {'yes' if r.agree else 'NO'}")
    rows.append("  the paper's conditions on chi, eta, psi: "
                + "; ".join(f"{c.split(' ', 1)[0]} {'holds' if h else 'fails'}" for c, h, _ in r.conditions))
    rows.append("  " + r.message)
    rows += [f"  note: {n}" for n in r.notes]
    return "\n".join(rows)
