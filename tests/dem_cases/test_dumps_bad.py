"""The dump reader: values bit for bit those of Python's float(), blocks read on demand, and every
bad dump refused with one line naming the file, the line and what is wrong (exit 2 from `dcw cg`):
non-finite values, binary data, a header claiming more rows than memory or the file allow, repeated
particle ids, zero atoms, rows of the wrong length."""
from __future__ import annotations

import numpy as np
import pytest

from coarse.errors import CoarseInputError
from coarse.fields import Particles
from dem_cases import dumps
from dem_cases.errors import DemInputError
from tests.coarse.test_field_combinations import CONTACT_COLUMNS, dcw, synthetic_run, write_dump


def _cg(atoms, local=None):
    extra = ["--contacts", local, "--contact-columns", CONTACT_COLUMNS] if local else []
    return dcw("cg", atoms, *extra, "--timestep", "1e-5", "--bins", "4", "--width", "2d",
               "--fields", "density,contact_stress" if local else "density")


def _one_line(rc, err, *words):
    assert rc == 2, (rc, err)
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for w in words:
        assert w in err, (w, err)


def _replace_line(path, lineno, text):
    lines = path.read_text().splitlines(keepends=True)
    lines[lineno - 1] = text + "\n"
    path.write_text("".join(lines))


# ------------------------------------------------------------------------------------------ values
def test_values_are_bit_for_bit_pythons_float(tmp_path):
    rng = np.random.default_rng(5)
    vals = rng.normal(size=(500, 7)) * 10.0 ** rng.integers(-300, 300, (500, 7))
    vals[0, :3] = [5e-324, 1.7976931348623157e308, -0.0]
    rows = np.column_stack([np.arange(1, 501), vals])
    p = tmp_path / "v.dump"
    write_dump(p, [(0, rows)], columns="id a b c d e f g")
    text_values = [float(v) for line in p.read_text().splitlines()[9:] for v in line.split()]
    (frame,) = dumps.read_dump(p)
    assert frame.data.tobytes() == np.array(text_values).reshape(500, 8).tobytes()
    assert frame.data_line == 10 and frame.columns == tuple("id a b c d e f g".split())


def test_columns_subset_and_index(tmp_path):
    atoms, local, rows = synthetic_run(tmp_path, n_frames=3)
    whole = dumps.read_dump(atoms)
    sub = list(dumps.iter_dump(atoms, columns=["mass", "x"]))
    assert sub[1].columns == ("x", "mass")
    np.testing.assert_array_equal(sub[1].data, whole[1].columns_of("x", "mass"))
    idx = dumps.DumpIndex(local)
    assert idx.steps == [0, 1000, 2000] and 1000 in idx and 5 not in idx
    layout = dumps.pair_gran_local_layout(CONTACT_COLUMNS.split(","))
    for f in dumps.iter_dump(local):
        want = dumps.contact_fields(f, layout)
        got = idx.contact_fields(f.step, layout)
        assert set(got) == set(want)
        for k in want:
            np.testing.assert_array_equal(got[k], want[k])
    atoms_idx = dumps.DumpIndex(atoms)
    f = atoms_idx.frame(2000)
    assert f.data_line == whole[2].data_line and f.data.tobytes() == whole[2].data.tobytes()
    with pytest.raises(DemInputError, match="no block for step 7"):
        atoms_idx.frame(7)


@pytest.mark.parametrize("chunk", [7, 37, 1000])
def test_values_cut_by_the_read_ahead_are_read_whole(tmp_path, monkeypatch, chunk):
    atoms, local, _ = synthetic_run(tmp_path, n_frames=3)
    want = [dumps.read_dump(atoms), dumps.read_dump(local)]
    monkeypatch.setattr(dumps._Lines, "CHUNK", chunk)  # every value and header straddles some boundary
    got = [dumps.read_dump(atoms), dumps.read_dump(local)]
    for a, b in zip(want, got):
        assert [f.step for f in a] == [f.step for f in b]
        for fa, fb in zip(a, b):
            assert fa.data.tobytes() == fb.data.tobytes() and fa.data_line == fb.data_line
    assert dumps.DumpIndex(local).frame(2000).data.tobytes() == want[1][2].data.tobytes()


# -------------------------------------------------------------------------------------- bad dumps
@pytest.mark.parametrize("value,column", [("nan", "x"), ("inf", "vy"), ("-inf", "mass")])
def test_non_finite_particle_values(tmp_path, value, column):
    atoms, _, _ = synthetic_run(tmp_path)
    names = "id type x y z vx vy vz radius mass".split()
    lines = atoms.read_text().splitlines()
    row = lines[14].split()  # line 15: the 6th atom of the first frame
    row[names.index(column)] = value
    _replace_line(atoms, 15, " ".join(row))
    _one_line(*_cg(atoms)[::2], str(atoms), "line 15", f"column {column} =", "not finite")


def test_non_finite_contact_force(tmp_path):
    atoms, local, _ = synthetic_run(tmp_path)
    row = local.read_text().splitlines()[11].split()
    row[9] = "nan"  # force x (columns: pos 6, id 3, force 3, delta)
    _replace_line(local, 12, " ".join(row))
    _one_line(*_cg(atoms, local)[::2], str(local), "line 12", "c_cpgl[10] = nan", "not finite")


def test_the_nan_reporter_names_the_row():
    pos = np.zeros((5, 3))
    pos[3, 2] = np.nan
    with pytest.raises(CoarseInputError, match=r"position\[3\] = \[ 0\.  0\. nan\]: not finite"):
        Particles(pos, np.zeros((5, 3)), np.ones(5), np.ones(5))


def test_binary_dump(tmp_path):
    p = tmp_path / "b.dump"
    p.write_bytes(bytes(np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8)))
    _one_line(*_cg(p)[::2], str(p), "line 1", "binary data")


def test_header_claiming_a_trillion_atoms(tmp_path):
    atoms, _, _ = synthetic_run(tmp_path)
    _replace_line(atoms, 4, "999999999999")
    rc, _, err = _cg(atoms)
    # 10^12 rows x 10 columns x 8 bytes, refused before anything is allocated
    _one_line(rc, err, str(atoms), "line 9", "999999999999 rows x 10 columns", "80 TB", "DCW_MAX_DUMP_BYTES")


def test_header_claiming_more_rows_than_the_file_holds(tmp_path):
    atoms, _, _ = synthetic_run(tmp_path)
    _replace_line(atoms, 4, "5000000")  # 400 MB as float64: under the limit, but the file is a few kB
    _one_line(*_cg(atoms)[::2], str(atoms), "5000000 rows x 10 columns", "follow", "truncated")


def test_memory_limit_is_adjustable(tmp_path, monkeypatch):
    atoms, _, _ = synthetic_run(tmp_path)
    monkeypatch.setenv("DCW_MAX_DUMP_BYTES", "1000")  # 60 atoms x 10 columns x 8 B = 4.8 kB
    _one_line(*_cg(atoms)[::2], "4.8 kB as float64", "limit of 1 kB")
    monkeypatch.setenv("DCW_MAX_DUMP_BYTES", "lots")
    _one_line(*_cg(atoms)[::2], "DCW_MAX_DUMP_BYTES = 'lots'", "number of bytes")
    monkeypatch.setenv("DCW_MAX_DUMP_BYTES", "1e9")
    assert _cg(atoms)[0] == 0


def test_duplicate_particle_ids(tmp_path):
    atoms, _, _ = synthetic_run(tmp_path)
    lines = atoms.read_text().splitlines()
    first_id = lines[9].split()[0]
    row = lines[20].split()
    row[0] = first_id  # line 21 repeats the id of line 10
    _replace_line(atoms, 21, " ".join(row))
    _one_line(*_cg(atoms)[::2], str(atoms), "line 21", f"particle id {first_id} appears again", "line 10", "unique")


def test_zero_atoms(tmp_path):
    p = tmp_path / "z.dump"
    write_dump(p, [(0, np.zeros((0, 10)))])
    with pytest.raises(DemInputError, match=r"z\.dump: line 4: step 0 has 0 atoms"):
        dumps.read_particle_frames(p)
    assert len(dumps.read_dump(p)) == 1  # a reader of any dump still sees the empty block


def test_no_frames_and_local_blocks(tmp_path):
    p = tmp_path / "e.dump"
    p.write_text("")
    with pytest.raises(DemInputError, match="no frames"):
        dumps.read_particle_frames(p)
    _, local, _ = synthetic_run(tmp_path)
    with pytest.raises(DemInputError, match=r"line 9: step 0 is a dump local block"):
        dumps.read_particle_frames(local)


@pytest.mark.parametrize("text,words", [("1 2 3", "a row of other than 10 values"),
                                        ("1 1 0.1 0.1 0.1 0 0 0 0.001 1e-5 7", "a row of other than 10 values"),
                                        ("1 1 0.1 0,1 0.1 0 0 0 0.001 1e-5", "'0,1' is not a number"),
                                        ("1 1 0.1 abc 0.1 0 0 0 0.001 1e-5", "'abc' is not a number")])
def test_malformed_rows(tmp_path, text, words):
    atoms, _, _ = synthetic_run(tmp_path)
    _replace_line(atoms, 30, text)
    _one_line(*_cg(atoms)[::2], str(atoms), "line 30", words)


def test_truncated_mid_row(tmp_path):
    atoms, _, _ = synthetic_run(tmp_path)
    text = atoms.read_text()
    atoms.write_text(text[: len(text) - 20])
    _one_line(*_cg(atoms)[::2], str(atoms), "truncated")
