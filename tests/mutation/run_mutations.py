"""Mutation check: deliberate one-line bugs that the test suite must catch.

Each mutation is applied to a fresh copy of the repository's tracked files (as they are in the
working tree) in a temporary directory — never to the tree itself — and the tests named for it run
there, with that copy first on ``sys.path``. A mutation counts as caught when at least one of its
tests fails; the same tests must all pass on an unmutated copy first (else a failure would prove
nothing). None of the catching tests is ``test_check_passes_on_committed_references``: the
committed CG references were made by the code under test, so they are not evidence here.

Run by hand (4-9 minutes on two shared cores: a copy of the tree and a pytest run per mutation;
LIGGGHTS for the store mutations)::

    .venv/bin/python tests/mutation/run_mutations.py            # all mutations
    .venv/bin/python tests/mutation/run_mutations.py --only cg-kinetic-xz-doubled --json

Exit status 0 when every mutation is caught, 1 otherwise (the table says which was not).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SELF_MADE_REFERENCES = "test_check_passes_on_committed_references"


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # file relative to the repository root
    old: str  # exactly one occurrence in the file
    new: str
    tests: tuple  # pytest node ids; any one failing catches the mutation


HAND = "tests/coarse/test_hand_computed.py"
STEADY = "tests/dem_cases/test_steady_units.py"
TERMS = "tests/coarse/test_stress_budget_terms.py"
LIMITS = "tests/dem_cases/test_timestep_hand_limits.py"
CONTINUUM_LIMITS = "tests/continuum/test_stability_hand_limits.py"
CORRELATED = "tests/reports/test_fit_uncertainty_correlated.py"
KEYS = "tests/dem_cases/test_case_keys.py"
LOCKS = "tests/hardening/test_lock_states.py"
KINDS = "tests/hardening/test_output_kinds.py"
MUTATIONS = (
    Mutation("cg-kinetic-xz-doubled", "coarse/scatter.py",
             # the kinetic stress's one accumulation (_add_kinetic, used by every kinetic scatter)
             "\n    flat[o + 4] += wt * dx * dz", "\n    flat[o + 4] += 2.0 * wt * dx * dz",
             (f"{HAND}::test_kinetic_stress_two_particles_velocity_at_the_grid",
              f"{HAND}::test_kinetic_stress_three_particles_full_tensor")),
    Mutation("cg-cylindrical-branch-midpoint", "coarse/fields.py",
             "mid = start - 0.5 * b", "mid = start - b",
             ("tests/coarse/test_fields.py::test_integrals_cylindrical",)),
    Mutation("cg-lucy-antiderivative", "coarse/kernels.py",
             "g = 1.25 * q * (1.0 + q * q * (-2.0 + q * (2.0 - 0.6 * q)))",
             "g = 1.25 * q * (1.0 + q * q * (-2.0 + q * (2.0 - 0.5 * q)))",
             (f"{HAND}::test_lucy_point_weights_from_the_polynomial",)),
    Mutation("kernel-integrand-field-b", "continuum/kernel.py",
             "out[:, 0] = 0.5 * y[:, 0] ** 2", "out[:, 0] = 0.5 * y[:, 1] ** 2",
             ("tests/dem_cases/test_cli_kernel.py::test_planar_and_contact_table",)),
    Mutation("force-law-tangential-projection", "continuum/forcelaw.py",
             "self.c_t(s)[..., None] * (dv - dvn[..., None] * yhat)",
             "self.c_t(s)[..., None] * (dv + dvn[..., None] * yhat)",
             ("tests/dem_cases/test_cli_kernel.py::test_planar_and_contact_table",)),
    Mutation("stencil-grad-div-cross-term", "continuum/stencil.py",
             "r1 = (nu + lam) * axx + nu * ayy + lam * bxy - vx * ax - vy * ay + f1",
             "r1 = (nu + lam) * axx + nu * ayy - lam * bxy - vx * ax - vy * ay + f1",
             ("tests/continuum/test_vibrating_bed.py::test_printed_form_growth_rate_matches_linear_prediction",
              "tests/continuum/test_vibrating_bed.py::test_free_slip_vortex_decays_as_the_exact_solution")),
    # the stored Coulomb flags (every run's flags now come with its applied forces, so the store's own
    # re-test of a dumped force is reached only without them: the flags as written are mutated)
    Mutation("store-cap-never-flags", "dem_cases/store.py",
             'self.ds["capped"].add(capped)', 'self.ds["capped"].add(np.zeros_like(capped))',
             ("tests/dem_cases/test_dem_runs.py::test_glass_cap_counts_recomputed_from_the_stored_forces",)),
    Mutation("store-container-one-step-late", "dem_cases/store.py",
             'disp = container["amplitude"] * np.sin(container["omega"] * t)',
             'disp = container["amplitude"] * np.sin(container["omega"] * (t - float(self.timestep)))',
             ("tests/dem_cases/test_dem_runs.py::test_vibrating_bed_container_moves_as_prescribed",)),
) + (
    # ---- scale: a units slip that data of order one cannot show
    Mutation("steady-drift-span-squared", "dem_cases/steady.py",
             "    drift = abs(coef[1]) * span\n", "    drift = abs(coef[1]) * span * span\n",
             (f"{STEADY}::test_drift_of_a_ramp_is_its_rise_over_the_window",
              f"{STEADY}::test_verdict_is_the_same_in_every_unit_of_time_and_energy")),
    Mutation("steady-window-in-seconds", "dem_cases/steady.py",
             "t0 = time[-1] - window_fraction * (time[-1] - time[0])", "t0 = time[-1] - window_fraction",
             (f"{STEADY}::test_drift_of_a_ramp_is_its_rise_over_the_window",)),
    Mutation("steady-tolerance-absolute", "dem_cases/steady.py",
             "flat = bool(drift <= N_SIGMA * fluct + REL_TOL * abs(mean))", "flat = bool(drift <= N_SIGMA * fluct + REL_TOL)",
             (f"{STEADY}::test_a_second_series_drifting_in_small_units_spoils_steady",
              f"{STEADY}::test_verdict_is_the_same_in_every_unit_of_time_and_energy")),
    Mutation("ringdown-transient-in-seconds", "reports/fits/ringdown.py",
             "min(TRANSIENT_DECAY_TIMES / gamma, TRANSIENT_RECORD_FRACTION * span)",
             "min(TRANSIENT_DECAY_TIMES, TRANSIENT_RECORD_FRACTION * span)",
             ("tests/reports/test_fit_units_invariance.py::test_the_fit_is_the_same_in_every_unit_of_time_and_amplitude",)),
    Mutation("stability-euler-advection-nu-over-speed", "continuum/stability.py",
             "min(1.0 / speed_h, 2.0 * nu / speed**2)", "min(1.0 / speed_h, 2.0 * nu / speed)",
             (f"{CONTINUUM_LIMITS}::test_advective_limits_by_hand",)),
    Mutation("stability-wall-stiffening-per-cell", "continuum/stability.py",
             "(math.sqrt(1.0 + (h * k) ** 2) - 1.0) / h**2", "(math.sqrt(1.0 + (h * k) ** 2) - 1.0) / h",
             (f"{CONTINUUM_LIMITS}::test_wall_stiffening_by_hand",)),
    Mutation("stability-forcing-period-from-hertz", "continuum/stability.py",
             "period = 2.0 * math.pi / omega", "period = 1.0 / omega",
             (f"{CONTINUUM_LIMITS}::test_forcing_period_limit_by_hand",)),
    # ---- degenerate configurations: the term is zero, or both spheres are equal, in the old tests
    Mutation("budget-affine-normal-takes-gamma-t", "coarse/stress_budget.py",
             '"affine_normal": (-split.gamma_n * v_n)[:, None] * e_n', '"affine_normal": (-split.gamma_t * v_n)[:, None] * e_n',
             (f"{TERMS}::test_extension_normal_dashpot_and_its_affine_prediction_by_hand",)),
    Mutation("split-normal-dashpot-share-takes-gamma-t", "coarse/stress_split.py",
             "dashpot_normal = (-gn * v_n)[:, None] * e_n", "dashpot_normal = (-gt * v_n)[:, None] * e_n",
             (f"{TERMS}::test_extension_normal_dashpot_and_its_affine_prediction_by_hand",
              f"{TERMS}::test_unequal_spinning_pair_by_hand")),
    Mutation("split-spin-slip-sign", "coarse/stress_split.py",
             "v_t = v_t + np.cross(-b, w_r)", "v_t = v_t + np.cross(b, w_r)",
             (f"{TERMS}::test_rigid_rotation_with_spins_dissipates_nothing", f"{TERMS}::test_unequal_spinning_pair_by_hand")),
    Mutation("split-spin-lever-of-sphere-i", "coarse/stress_split.py",
             "w_r = (c_i * data.omega_i + c_j * data.omega_j)", "w_r = (c_i * data.omega_i + c_i * data.omega_j)",
             (f"{TERMS}::test_unequal_spinning_pair_by_hand",)),
    Mutation("pair-reduced-mass-of-equal-spheres", "continuum/forcelaw.py",
             "self.m_i * self.m_j / (self.m_i + self.m_j)", "self.m_i * self.m_i / (self.m_i + self.m_j)",
             (f"{TERMS}::test_unequal_spinning_pair_by_hand", f"{TERMS}::test_unequal_hertz_pair_coefficients_by_hand")),
    Mutation("pair-reduced-radius-of-equal-spheres", "continuum/forcelaw.py",
             "self.r_i * self.r_j / (self.r_i + self.r_j)", "self.r_i * self.r_i / (self.r_i + self.r_j)",
             (f"{TERMS}::test_unequal_hertz_pair_coefficients_by_hand",)),
    # ---- expected values from the code under test: the limits pinned by hand
    Mutation("timestep-wall-collision-time-ignored", "dem_cases/timestep.py",
             "forcelaw.collision_time(material.wall, small, impact_speed))",
             "forcelaw.collision_time(material.contact, small, impact_speed))",
             (f"{LIMITS}::test_a_stiffer_wall_sets_the_collision_limit", f"{LIMITS}::test_hertz_wall_of_its_own_modulus")),
    Mutation("timestep-smallest-grain-of-the-range", "dem_cases/timestep.py",
             "d_min = particles.diameter * (1.0 - 0.5 * particles.polydispersity)",
             "d_min = particles.diameter * (1.0 - particles.polydispersity)",
             (f"{LIMITS}::test_polydisperse_smallest_grain_sets_the_limits", f"{LIMITS}::test_glass_limits_by_hand")),
    Mutation("timestep-wall-overlap-from-the-pair-law", "dem_cases/timestep.py",
             "impact_overlap(material.contact, pair, impact_speed, wall_law)",
             "impact_overlap(material.contact, pair, impact_speed)",
             (f"{LIMITS}::test_hertz_wall_of_its_own_modulus",)),
    Mutation("timestep-rayleigh-diameter-for-radius", "continuum/forcelaw.py",
             "return math.pi * particles.radius * math.sqrt(particles.density / g)",
             "return math.pi * particles.diameter * math.sqrt(particles.density / g)",
             (f"{LIMITS}::test_glass_limits_by_hand",)),
    # ---- branches reached, not asserted: the correlated-residual branch of the AR(1) fit
    Mutation("ar1-inadequacy-never-detected", "reports/fits/noise.py",
             "if abs(r1) <= INNOVATION_LAG1_SIGMAS / math.sqrt(n):", "if abs(r1) <= INNOVATION_LAG1_SIGMAS:",
             (f"{CORRELATED}::test_error_matches_scatter_when_the_residuals_are_not_ar1",)),
    Mutation("ar-residual-model-of-order-one", "reports/fits/noise.py",
             "AR_MAX_ORDER = 10", "AR_MAX_ORDER = 1",
             (f"{CORRELATED}::test_error_matches_scatter_when_the_residuals_are_not_ar1",)),
    Mutation("ar-sandwich-whitening-not-transposed", "reports/fits/noise.py",
             "out[:-1] -= phi / s * v[1:]", "out[1:] -= phi / s * v[:-1]",
             (f"{CORRELATED}::test_sandwich_is_the_gls_covariance_when_the_residuals_are_the_assumed_ar1",)),
    # ---- data safety beyond the simplest route: keys, locks, output guards
    Mutation("dem-key-drops-params", "dem_cases/campaign.py",
             '"params": spec.params,\n               "material": material_content, "code": code_version(only=DEM_CODE)',
             '\n               "material": material_content, "code": code_version(only=DEM_CODE)',
             (f"{KEYS}::test_every_input_changes_both_keys", f"{KEYS}::test_a_sweeps_cases_get_distinct_directories")),
    Mutation("case-key-drops-size", "dem_cases/campaign.py",
             '"size": spec.size, "seed": spec.seed, "params": spec.params,\n               "material": material_content, "code": code,',
             '"seed": spec.seed, "params": spec.params,\n               "material": material_content, "code": code,',
             (f"{KEYS}::test_every_input_changes_both_keys",)),
    Mutation("case-key-truncated-to-two-hex-digits", "dem_cases/campaign.py",
             "hexdigest()[:12]\n\n\ndef case_dir", "hexdigest()[:2]\n\n\ndef case_dir",
             (f"{KEYS}::test_every_input_changes_both_keys",)),
    Mutation("material-dict-drops-wall-overrides", "continuum/material.py",
             'if wall:\n            out["wall"] = wall', 'if wall and not wall:\n            out["wall"] = wall',
             (f"{KEYS}::test_every_input_changes_both_keys",)),
    Mutation("preparation-key-ignores-ranks", "dem_cases/prepared_states.py",
             'h.update(f"\\0ranks {int(n_procs)}\\0".encode())', "pass",
             (f"{KEYS}::test_every_input_of_a_shared_preparation_changes_its_key",)),
    Mutation("lock-waits-for-a-live-holder", "dem_cases/atomic.py",
             "if not _holder_is_dead(directory) or time.monotonic() > deadline:", "if time.monotonic() > deadline:",
             (f"{LOCKS}::test_a_live_holder_is_refused_at_once",)),
    Mutation("lock-no-grace-for-a-dead-holder", "dem_cases/atomic.py",
             "DEAD_HOLDER_GRACE_S = 15.0", "DEAD_HOLDER_GRACE_S = 0.0",
             (f"{LOCKS}::test_a_dead_holders_exiting_worker_is_waited_for",)),
    Mutation("lock-zombie-holder-alive", "dem_cases/atomic.py",
             'return state not in ("Z", "X")', "return True",
             (f"{LOCKS}::test_a_zombie_holder_counts_as_dead",)),
    Mutation("lock-judges-another-hosts-pid", "dem_cases/atomic.py",
             'if h.get("host") != socket.gethostname() or not isinstance(h.get("pid"), int):',
             'if not isinstance(h.get("pid"), int):',
             (f"{LOCKS}::test_a_holder_on_another_host_is_refused_at_once",)),
    Mutation("guard-ladder-replaces-any-dcw-json", "dem_cases/atomic.py",
             '"ladder": _json_kind("dcw-ladder"),', '"ladder": _json_kind("dcw-"),',
             (f"{KINDS}::test_every_file_is_replaced_by_its_own_kind_only",)),
    Mutation("guard-any-hdf5-format-is-fields", "dem_cases/atomic.py",
             'return bool(root and str(root[0].get("format", "")).startswith("dcw-fields"))',
             'return bool(root and "format" in root[0])',
             (f"{KINDS}::test_every_file_is_replaced_by_its_own_kind_only",)),
)


def tracked_files(root: Path) -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True)
    return [p for p in out.stdout.decode().split("\0") if p]


def copy_tree(root: Path, dest: Path) -> Path:
    """The tracked files of ``root`` as they are in its working tree, copied under ``dest``."""
    for rel in tracked_files(root):
        src = root / rel
        if src.is_file():  # a tracked file deleted in the working tree is left out, as the tree has it
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


def apply(tree: Path, m: Mutation) -> None:
    path = tree / m.path
    text = path.read_text()
    if text.count(m.old) != 1:
        raise SystemExit(f"mutation {m.name}: {m.path} holds {text.count(m.old)} copies of {m.old!r}, expected 1 "
                         "(the source changed: update the mutation)")
    path.write_text(text.replace(m.old, m.new))


def _env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.pop("NUMBA_CACHE_DIR", None)  # numba caches next to the copy's sources, never the tree's
    return env


def check_imports_from(tree: Path) -> None:
    """The copy, not the installed (editable) tree, is what the tests import."""
    code = "import coarse, continuum, dem_cases, reports; print(coarse.__file__, dem_cases.__file__)"
    out = subprocess.run([sys.executable, "-c", code], cwd=tree, env=_env(tree), capture_output=True, text=True)
    files = out.stdout.split()
    if out.returncode != 0 or not files or not all(Path(f).resolve().is_relative_to(tree.resolve()) for f in files):
        raise SystemExit(f"the copy at {tree} is not what Python imports: {out.stdout.strip()} {out.stderr.strip()}")


def run_tests(tree: Path, tests) -> dict:
    """node id -> "passed" | "failed" | "skipped" | "not run" for ``tests`` run by pytest in ``tree``."""
    report = tree / ".mutation-junit.xml"
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={report}", *tests]
    subprocess.run(cmd, cwd=tree, env=_env(tree), capture_output=True, text=True, timeout=1800)
    outcome = {}
    if report.exists():
        for case in ET.parse(report).getroot().iter("testcase"):
            module = case.get("classname", "").replace(".", "/") + ".py"
            node = f"{module}::{case.get('name')}"
            kids = {child.tag for child in case}
            outcome[node] = ("failed" if kids & {"failure", "error"} else "skipped" if "skipped" in kids else "passed")

    def of(test):  # a parametrised test passes when every one of its cases does
        cases = [v for node, v in outcome.items() if node == test or node.startswith(test + "[")]
        if not cases:
            return "not run"
        return "failed" if "failed" in cases else "passed" if all(v == "passed" for v in cases) else "skipped"
    return {t: of(t) for t in tests}


def check(mutations=MUTATIONS, root: Path = ROOT, log=print) -> dict:
    """Baseline (every named test passes unmutated), then each mutation; a JSON-able result."""
    for m in mutations:
        if any(SELF_MADE_REFERENCES in t for t in m.tests):
            raise SystemExit(f"mutation {m.name}: {SELF_MADE_REFERENCES} does not count as a catching test")
    with tempfile.TemporaryDirectory(prefix="dcw-mutation-") as tmp:
        t0 = time.perf_counter()
        base = copy_tree(root, Path(tmp) / "baseline")
        check_imports_from(base)
        every = sorted({t for m in mutations for t in m.tests})
        baseline = run_tests(base, every)
        shutil.rmtree(base)
        log(f"baseline: {sum(v == 'passed' for v in baseline.values())}/{len(every)} tests pass "
            f"({time.perf_counter() - t0:.0f} s)")
        rows = []
        for m in mutations:
            t1 = time.perf_counter()
            tree = copy_tree(root, Path(tmp) / m.name)
            apply(tree, m)
            outcome = run_tests(tree, m.tests)
            shutil.rmtree(tree)
            caught_by = [t for t, v in outcome.items() if v == "failed" and baseline[t] == "passed"]
            rows.append(dict(mutation=m.name, file=m.path, old=m.old, new=m.new, caught_by=caught_by,
                             outcome=outcome, wall_time_s=round(time.perf_counter() - t1, 1)))
            log(f"{m.name:34s} {'caught by ' + ', '.join(t.split('::')[-1] for t in caught_by) if caught_by else 'NOT CAUGHT'}"
                f" ({rows[-1]['wall_time_s']:.0f} s)")
    ok = all(v == "passed" for v in baseline.values()) and all(r["caught_by"] for r in rows)
    return dict(ok=ok, baseline=baseline, mutations=rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", action="append", metavar="NAME", help="run this mutation only (repeatable)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    chosen = MUTATIONS
    if args.only:
        names = {m.name for m in MUTATIONS}
        unknown = sorted(set(args.only) - names)
        if unknown:
            print(f"error: --only {unknown[0]}: unknown mutation; allowed: {', '.join(sorted(names))}", file=sys.stderr)
            return 2
        chosen = tuple(m for m in MUTATIONS if m.name in args.only)
    result = check(chosen, log=(lambda s: None) if args.json else print)
    if args.json:
        print(json.dumps(result, indent=2))
    elif not result["ok"]:
        bad = [t for t, v in result["baseline"].items() if v != "passed"]
        print("FAILED: " + (f"tests not passing without a mutation: {bad}" if bad else "some mutation was not caught"))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
