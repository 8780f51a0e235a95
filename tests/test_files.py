"""Files in and out: a Solution file is checked before it is trusted, a write names the user's path.

Reading (:mod:`redres.results.solution_file`): sizes from the zip directory and the ``.npy``
headers before anything is decompressed, every metadata field's type, and with a problem the
stored motion integrated again from its controls. Writing (:func:`redres._io.atomic_write`): a
missing, read-only or folder target is a FileAccessError naming the path, with no temporary file.
"""

import dataclasses
import io
import json
import os
import stat
import zipfile

import numpy as np
import pytest

import redres as rr
from redres.examples import paper_problem
from redres.results import solution_file


@pytest.fixture(scope="module")
def small():
    return paper_problem(N=20)


@pytest.fixture(scope="module")
def solved(small):
    return rr.solve_direct(small)


@pytest.fixture(scope="module")
def saved(solved, tmp_path_factory):
    return solved.save(tmp_path_factory.mktemp("files") / "sol.npz")


def _arrays(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _write(path, arrays, meta_changes=None):
    arrays = dict(arrays)
    if meta_changes:
        arrays["meta"] = np.array(json.dumps(json.loads(str(arrays["meta"])) | meta_changes))
    np.savez(path, **arrays)
    return path


# -- the stored motion is what its controls give ----------------------------------------------------


def test_an_edited_cost_is_refused_with_a_problem_and_kept_unjudged_without(saved, small, solved, tmp_path):
    # before: the cost 0.001 of a motion costing 2.291 loaded as it was (and saved again as its cost)
    bad = _write(tmp_path / "cheap.npz", _arrays(saved), {"cost": 0.001})
    with pytest.raises(
        rr.FileFormatError, match=r"its cost Q\* = 0\.001 is not the cost of its motion, 2\.29100"
    ):
        rr.Solution.load(bad, small)
    bare = rr.Solution.load(bad)  # no problem: the stored numbers, success unknown
    assert bare.cost == 0.001 and bare.summary()["success"] is None


def test_zeroed_controls_are_refused_naming_the_gap(saved, small, tmp_path):
    # before: loaded, and judged on nodes 0.13 rad from the motion its controls produce
    arrays = _arrays(saved)
    arrays["v"] = np.zeros_like(arrays["v"])
    with pytest.raises(
        rr.FileFormatError,
        match=r"its theta is not the motion its controls v give from its θ\(t₀\) \(by 0\.1\d+ at t = ",
    ):
        rr.Solution.load(_write(tmp_path / "zero.npz", arrays), small)


def test_a_file_a_solve_wrote_loads_with_its_numbers(saved, small, solved):
    back = rr.Solution.load(saved, small)
    np.testing.assert_array_equal(back.theta, solved.theta)
    assert back.cost == solved.cost and back.success == solved.success


def test_an_edited_node_or_cost_term_is_refused(saved, small, tmp_path):
    arrays = _arrays(saved)
    arrays["theta_e"] = arrays["theta_e"] + 1e-6
    with pytest.raises(rr.FileFormatError, match="its theta_e is not the motion"):
        rr.Solution.load(_write(tmp_path / "te.npz", arrays), small)
    terms = json.loads(str(_arrays(saved)["meta"]))["cost_terms"] | {"pose": 0.0}
    with pytest.raises(rr.FileFormatError, match=r"its cost term 'pose' = 0\.0 is not its motion's"):
        rr.Solution.load(_write(tmp_path / "terms.npz", _arrays(saved), {"cost_terms": terms}), small)


# -- metadata fields of the right type ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"cost": "cheap"}, "cost"),  # before: loaded; repr() then raised ValueError
        ({"cost_terms": [1, 2]}, "cost_terms"),  # before: AttributeError
        ({"iterations": 2.5}, "iterations"),
        ({"extras": "x"}, "extras"),
        ({"converged": "yes"}, "converged"),
        ({"problem": [1]}, "problem"),
    ],
)
def test_a_metadata_field_of_the_wrong_type_is_named(saved, tmp_path, change, field):
    bad = _write(tmp_path / "meta.npz", _arrays(saved), change)
    with pytest.raises(rr.FileFormatError, match=f"metadata field '{field}' must be"):
        rr.Solution.load(bad)


# -- sizes before anything is decompressed -------------------------------------------------------------


def _reads(monkeypatch) -> list:
    """The arrays read from now on (one entry per array decompressed)."""
    reads, real = [], np.lib.format.read_array

    def read_array(*a, **k):
        out = real(*a, **k)
        reads.append(out.shape)
        return out

    monkeypatch.setattr(np.lib.format, "read_array", read_array)
    return reads


def test_a_member_that_claims_more_than_it_holds_is_refused_unread(saved, tmp_path, monkeypatch):
    # before: a 17 kB header that claims 10^11 floats raised a raw MemoryError
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**11,)})
    bad = tmp_path / "claims.npz"
    with zipfile.ZipFile(saved) as src, zipfile.ZipFile(bad, "w") as dst:
        for info in src.infolist():
            raw = src.read(info)
            dst.writestr(info.filename, header.getvalue() + b"\0" * 64 if info.filename == "u.npy" else raw)
    reads = _reads(monkeypatch)
    with pytest.raises(rr.FileFormatError, match=r"its array 'u' claims shape \(100000000000,\)"):
        rr.Solution.load(bad)
    assert reads == []


def test_a_zip_bomb_is_refused_before_it_is_decompressed(saved, tmp_path, monkeypatch):
    # before: a crafted 3.9 MB .npz decompressed to 3.9 GB before any check (here: the limit lowered
    # to 1 MiB and a member of 2 MiB of zeros, 2 kB compressed)
    bad = tmp_path / "bomb.npz"
    with zipfile.ZipFile(saved) as src, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info))
        buf = io.BytesIO()
        np.lib.format.write_array(buf, np.zeros(2**18))
        dst.writestr("history.zeros.npy", buf.getvalue())
    assert bad.stat().st_size < 100_000
    monkeypatch.setattr(solution_file, "MAX_FILE_BYTES", 2**20)
    reads = _reads(monkeypatch)
    with pytest.raises(
        rr.FileFormatError, match=r"declare 2\.0 MiB uncompressed, more than MAX_FILE_BYTES = 1 MiB"
    ):
        rr.Solution.load(bad)
    assert reads == []


def test_the_problems_shapes_are_checked_from_the_headers(solved, tmp_path, monkeypatch):
    reads = _reads(monkeypatch)
    with pytest.raises(rr.FileFormatError, match=r"theta has shape \(21, 3\), the problem needs \(31, 3\)"):
        rr.Solution.load(
            dataclasses.replace(solved, problem=None).save(tmp_path / "bare.npz"), paper_problem(N=30)
        )
    assert reads == [()]  # the metadata only


def test_an_object_array_is_refused_without_unpickling(saved, tmp_path):
    arrays = _arrays(saved) | {"psi": np.array([{"a": 1}], dtype=object)}
    bad = tmp_path / "objects.npz"
    np.savez(bad, **arrays)
    with pytest.raises(rr.FileFormatError, match=r"its array 'psi' has dtype object; .* holds numbers"):
        rr.Solution.load(bad)


def test_a_text_file_is_not_an_npz_and_the_message_does_not_suggest_pickle(tmp_path):
    # before: "Cannot load file containing pickled data when allow_pickle=False"
    text = tmp_path / "traj.npz"
    text.write_text("t,q1\n0.0,1.0\n")
    with pytest.raises(rr.FileFormatError, match=r"truncated or not an \.npz") as info:
        rr.Solution.load(text)
    assert "pickle" not in str(info.value)


# -- writes that cannot happen name the user's path -----------------------------------------------------


def _writers(sol):
    return {
        "save": sol.save,
        "to_csv": lambda p: sol.to_csv(p, rate=50),
        "to_json": lambda p: sol.to_json(p, rate=50),
    }


@pytest.mark.parametrize("writer", ["save", "to_csv", "to_json"])
def test_writing_into_a_missing_folder_or_onto_a_folder_names_the_path(solved, tmp_path, writer):
    # before: FileNotFoundError naming a hidden temporary file (.traj.csv.XXXX.tmp); onto a folder,
    # IsADirectoryError after leaving a temporary file behind
    write = _writers(solved)[writer]
    missing = tmp_path / "no" / "such" / "out.file"
    with pytest.raises(
        rr.FileAccessError, match=f"cannot write '{missing}': the folder '{missing.parent}' does not"
    ):
        write(missing)
    folder = tmp_path / "folder"
    folder.mkdir()
    with pytest.raises(rr.FileAccessError, match=f"cannot write '{folder}': it is a folder"):
        write(folder)
    plain = tmp_path / "plain"
    plain.write_text("")
    with pytest.raises(rr.FileAccessError, match="is not a folder"):
        write(plain / "out.file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "plain"]  # no temporary file
    assert not list(folder.iterdir())


@pytest.mark.parametrize("writer", ["save", "to_csv", "to_json"])
def test_a_write_never_replaces_what_is_not_a_regular_file(solved, tmp_path, writer):
    """A symbolic link, a FIFO and a device are refused by name and left as they are (0.4 renamed
    a file over each: the link's target kept its old content, the FIFO's reader got nothing, and
    as root /dev/full became a JSON file)."""
    write = _writers(solved)[writer]
    target = tmp_path / "target.txt"
    target.write_text("old")
    link = tmp_path / "link.out"
    link.symlink_to(target)
    with pytest.raises(rr.FileAccessError, match=f"cannot write '{link}': it is a symbolic link"):
        write(link)
    assert link.is_symlink() and target.read_text() == "old"
    fifo = tmp_path / "fifo.out"
    os.mkfifo(fifo)
    with pytest.raises(rr.FileAccessError, match=r"it is a FIFO \(named pipe\)"):
        write(fifo)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    with pytest.raises(rr.FileAccessError, match="it is a character device"):
        write("/dev/null")  # the same refusal as /dev/full: nothing is renamed over a device
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo.out", "link.out", "target.txt"]


def test_a_checkpoint_is_appended_only_to_a_regular_file(tmp_path):
    from redres.drivers.stage2.checkpoint import Checkpoint

    target = tmp_path / "runs.jsonl"
    target.write_text("")
    link = tmp_path / "link.jsonl"
    link.symlink_to(target)
    with pytest.raises(rr.FileAccessError, match=r"cannot write the checkpoint .* it is a symbolic link"):
        Checkpoint(link, "fp")
    fifo = tmp_path / "fifo.jsonl"
    os.mkfifo(fifo)
    with pytest.raises(rr.FileAccessError, match="it is a FIFO"):  # before: blocked, waiting for a reader
        Checkpoint(fifo, "fp")


def test_a_write_without_permission_names_the_folder(solved, tmp_path, monkeypatch):
    def refused(*a, **k):
        raise PermissionError(13, "Permission denied", str(tmp_path / ".out.npz.1234.tmp"))

    monkeypatch.setattr("tempfile.mkstemp", refused)  # as root a read-only folder is writable
    with pytest.raises(rr.FileAccessError, match=f"no permission to create files in '{tmp_path}'") as info:
        solved.save(tmp_path / "out.npz")
    assert ".tmp" not in str(info.value)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_a_file_access_error(solved, tmp_path):
    tmp_path.chmod(0o500)
    try:
        with pytest.raises(rr.FileAccessError, match="no permission"):
            solved.to_csv(tmp_path / "traj.csv", rate=50)
    finally:
        tmp_path.chmod(0o700)


def test_a_urdf_path_that_is_missing_or_a_folder_is_a_file_access_error(tmp_path):
    # before: a built-in FileNotFoundError
    with pytest.raises(rr.FileAccessError, match="no URDF file"):
        rr.SerialChain.from_urdf(tmp_path / "arm.urdf", end_effector="tool")
    with pytest.raises(rr.FileAccessError, match="it is a folder"):
        rr.SerialChain.from_urdf(tmp_path, end_effector="tool")
    assert issubclass(rr.FileAccessError, rr.RedresError) and issubclass(rr.FileAccessError, OSError)


def test_a_checkpoint_or_solution_file_that_cannot_be_opened_names_the_path(tmp_path):
    from redres.drivers.stage2.checkpoint import Checkpoint

    missing = tmp_path / "runs" / "stage2.jsonl"
    with pytest.raises(rr.FileAccessError, match=f"cannot write the checkpoint '{missing}': the folder"):
        Checkpoint(missing, "fp")  # before: a raw FileNotFoundError
    with pytest.raises(rr.FileAccessError, match=r"cannot write the checkpoint .* it is a folder"):
        Checkpoint(tmp_path, "fp")
    with pytest.raises(rr.FileAccessError, match=f"cannot read the Solution file '{tmp_path / 'a.npz'}'"):
        rr.Solution.load(tmp_path / "a.npz")
