"""What wmm writes and reads: targets it must not replace, outputs it cannot write, inputs
crafted to break it, and signals at the moments of saving that used to break it.

The signal tests stop real ``wmm`` processes at points they announce: a stage of saving
(``WMM_TEST_STAGE``), or the import of a module or the initialisation of a C extension (a
``sitecustomize`` hook of the child's own, below). No test sleeps.
"""

from __future__ import annotations

import errno
import json
import math
import os
import signal
import stat
import subprocess
import sys
import tempfile
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import default_signals

import wmm
from wmm._files import atomic_write, check_file_target
from wmm._signals import STAGE_VARIABLE, deferred_signals
from wmm.cli import main, summary_table
from wmm.io.limit_report import limit_usage
from wmm.io.result import check_writable

WMM = str(Path(sys.executable).with_name("wmm"))


def leftovers(directory: Path) -> list[str]:
    """Temporary files or directories a writer left in ``directory`` (the lock is not one)."""
    return [p.name for p in directory.iterdir() if ".tmp" in p.name or p.name.endswith(".old")]


def _run(robot, duration: float = 0.2) -> wmm.Result:
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot)
    return wmm.simulate(robot, scenario.controller(setup=setup), setup.q0, setup.nu0, duration)


@pytest.fixture()
def saved(robot, tmp_path) -> Path:
    """A whole result of 201 samples, without figures."""
    _run(robot).save(tmp_path / "good", plots=False)
    return tmp_path / "good"


def _snapshot(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


# --------------------------------------------------------------------------- file targets
def _specials(tmp_path: Path) -> dict[str, Path]:
    """A symbolic link to a file, a dangling one, a FIFO and a directory."""
    target = tmp_path / "target.html"
    target.write_text("keep me")
    paths = {"link": tmp_path / "link.html", "dangling": tmp_path / "dangling.html",
             "fifo": tmp_path / "fifo.html", "directory": tmp_path / "dir.html"}
    paths["link"].symlink_to(target)
    paths["dangling"].symlink_to(tmp_path / "nowhere.html")
    os.mkfifo(paths["fifo"])
    paths["directory"].mkdir()
    return paths


@pytest.mark.parametrize("kind, message", [
    ("link", "is a symbolic link to"), ("dangling", "is a symbolic link to"),
    ("fifo", "is a FIFO, not a regular file"), ("directory", "is a directory, not a regular")])
def test_atomic_write_never_replaces_what_is_not_a_regular_file(tmp_path, kind, message):
    path = _specials(tmp_path)[kind]
    before = os.lstat(path)
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        atomic_write(path, lambda f: f.write(b"new"))
    after = os.lstat(path)
    assert (stat.S_IFMT(after.st_mode), after.st_ino) == (stat.S_IFMT(before.st_mode),
                                                           before.st_ino)
    assert (tmp_path / "target.html").read_text() == "keep me"
    assert leftovers(tmp_path) == []


def test_atomic_write_names_a_missing_directory(tmp_path):
    with pytest.raises(wmm.InvalidArgumentError, match="nodir' does not exist"):
        atomic_write(tmp_path / "nodir" / "x.html", lambda f: f.write(b"x"))
    assert not (tmp_path / "nodir").exists()


def test_atomic_write_refuses_a_link_that_appears_while_it_writes(tmp_path):
    """Checked again just before the rename: a link put in place meanwhile stays."""
    path, target = tmp_path / "a.html", tmp_path / "target"
    target.write_text("keep me")

    def write(f):
        f.write(b"new")
        path.symlink_to(target)

    with pytest.raises(wmm.InvalidArgumentError, match="symbolic link"):
        atomic_write(path, write)
    assert path.is_symlink() and target.read_text() == "keep me"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("kind", ["link", "dangling", "fifo", "missing-directory"])
def test_animate_refuses_an_html_target_before_starting_the_viewer(saved, tmp_path, kind,
                                                                   monkeypatch):
    from wmm.io import viewer as visualization

    started = []
    monkeypatch.setattr(visualization.Viewer, "__init__",
                        lambda self, *a, **k: started.append(1) or pytest.fail("started"))
    path = (tmp_path / "nodir" / "x.html" if kind == "missing-directory"
            else _specials(tmp_path)[kind])
    result = CliRunner().invoke(main, ["animate", str(saved), "--html", str(path)])
    assert result.exit_code == 2, result.output
    expected = {"link": "is a symbolic link", "dangling": "is a symbolic link",
                "fifo": "is a FIFO", "missing-directory": "does not exist; create it first"}
    assert "Invalid value for --html" in result.output and expected[kind] in result.output
    assert str(path) in result.output and "Traceback" not in result.output
    assert not started
    if kind != "missing-directory":
        assert (tmp_path / "target.html").read_text() == "keep me"


def test_check_file_target_accepts_a_new_name_and_a_regular_file(tmp_path):
    assert check_file_target(tmp_path / "new.html") == tmp_path / "new.html"
    (tmp_path / "old.html").write_text("x")
    assert check_file_target(tmp_path / "old.html") == tmp_path / "old.html"


@pytest.mark.parametrize("file_type, name", [
    (stat.S_IFLNK, "a symbolic link"), (stat.S_IFDIR, "a directory"), (stat.S_IFIFO, "a FIFO"),
    (stat.S_IFCHR, "a character device"), (stat.S_IFBLK, "a block device"),
    (stat.S_IFSOCK, "a socket"), (stat.S_IFREG, "not a regular file")])
def test_each_kind_of_file_is_named_by_its_type_bits(file_type, name):
    """The kinds a refusal names, from the mode's type bits (``stat.S_IF*``: devices and
    sockets cannot be made in a test everywhere)."""
    from wmm._files import _kind

    assert _kind(file_type | 0o640) == name


def test_a_device_is_refused_by_name(tmp_path):
    with pytest.raises(wmm.InvalidArgumentError, match=r"^path '/dev/null': is a character "
                       r"device, not a regular file; wmm writes a new file"):
        check_file_target("/dev/null")


# --------------------------------------------------------------------------- result directories
def test_a_result_never_replaces_a_link(robot, saved, tmp_path):
    """A symbolic link to a result directory, and a dangling one: refused at save, the link
    and the directory it names untouched."""
    link, dangling = tmp_path / "link", tmp_path / "dangling"
    link.symlink_to(saved)
    dangling.symlink_to(tmp_path / "nowhere")
    before = _snapshot(saved)
    result = _run(robot, 0.1)
    for path in (link, dangling):
        with pytest.raises(wmm.InvalidArgumentError, match="is a symbolic link"):
            result.save(path, plots=False)
        assert path.is_symlink()
    assert _snapshot(saved) == before and not (tmp_path / "nowhere").exists()
    assert leftovers(tmp_path) == []


def _immutable(path: Path) -> None:
    """Make ``path`` immutable (chattr +i), or skip where that cannot be done."""
    done = subprocess.run(["chattr", "+i", str(path)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"chattr +i is not available here: {done.stderr.decode().strip()}")


@pytest.mark.parametrize("out, message", [
    (".", "names no directory of its own"),
    ("", "names no directory of its own"),
    ("/", "names no directory of its own"),
    ("x/..", "names no directory of its own"),
    ("link", "is a symbolic link (to"),
    ("dangling", "is a symbolic link (to"),
    ("file", "exists and is not a directory"),
    ("immutable", "holds files that cannot be replaced (the directory is not writable, or "
     "immutable); give another directory"),
    ("n" * 242, "its name is 242 bytes long; at most 241"),
    ("n" * 300, "its name is 300 bytes long; at most 241"),
    ("file/run", "cannot write there"),
])
def test_an_out_that_can_never_be_written_is_refused_before_the_run(saved, tmp_path,
                                                                    monkeypatch, out, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "x").mkdir()
    (tmp_path / "link").symlink_to(saved)
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    if out == "immutable":
        (tmp_path / "immutable").mkdir()
        (tmp_path / "immutable" / "results.npz").write_text("old")
        _immutable(tmp_path / "immutable")
    before = sorted(p.name for p in tmp_path.iterdir())
    try:
        result = CliRunner().invoke(main, ["simulate", "--no-progress", "--out", out])
        with pytest.raises(wmm.InvalidArgumentError, match=message.split(" (")[0]):
            check_writable(out)
    finally:
        subprocess.run(["chattr", "-i", str(tmp_path / "immutable")], capture_output=True)
    assert result.exit_code == 2, result.output
    assert "Invalid value for --out" in result.output and message in result.output
    assert "computed-torque:" not in result.output  # refused before the run
    assert "Traceback" not in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_the_longest_name_allowed_is_written(robot, tmp_path):
    out = tmp_path / ("n" * 241)
    check_writable(out)
    _run(robot, 0.05).save(out, plots=False)
    assert wmm.Result.load(out).t.size == 51 and leftovers(tmp_path) == []


def test_a_name_longer_than_the_filesystem_holds_is_found_by_the_probe(tmp_path,
                                                                        monkeypatch):
    """A filesystem that claims longer names than it holds: the probe, named as the staging
    directory beside the result is, fails before the run (a short name would pass)."""
    from wmm.io import storage

    monkeypatch.setattr(storage, "_name_limit", lambda directory: 10_000)
    out = tmp_path / ("n" * 250)  # the staging name ".nnn….XXXXXXXX.tmp" is 264 bytes
    with pytest.raises(wmm.InvalidArgumentError, match=r"nnn': cannot write there: File name "
                       r"too long$"):
        check_writable(out)
    assert list(tmp_path.iterdir()) == []


def _no_space_under(directory: Path, monkeypatch) -> list[Path]:
    """``np.savez`` fails with ENOSPC for files staged in ``directory`` (a full disk)."""
    real, refused = np.savez, []

    def savez(file, *args, **kwargs):
        path = Path(getattr(file, "name", file))
        if path.parent.parent == directory:  # <directory>/.<name>.XXXX.tmp/results.npz
            refused.append(path)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(file, *args, **kwargs)

    monkeypatch.setattr(np, "savez", savez)
    return refused


def test_a_full_disk_at_save_writes_the_samples_elsewhere_and_says_where(saved, tmp_path,
                                                                         monkeypatch):
    fallback_root = tmp_path / "elsewhere"
    fallback_root.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(fallback_root))
    out = tmp_path / "run"
    (out).mkdir()
    (out / "old.txt").write_text("an earlier result")
    refused = _no_space_under(tmp_path, monkeypatch)
    result = CliRunner().invoke(main, ["simulate", "--duration", "0.2", "--no-progress",
                                       "--out", str(out)])
    assert refused and result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    (fallback,) = [p for p in fallback_root.iterdir() if p.is_dir()]
    lines = [line for line in result.output.splitlines() if line.startswith("error:")]
    assert lines == [f"error: the samples were not written to {out}: No space left on device; "
                     f"they were written to {fallback} instead (results.npz and summary.json, "
                     "no figures)"]
    assert wmm.Result.load(fallback).t.size == 201
    assert f"wrote {fallback}/results.npz, summary.json\n" in result.output
    assert lines[0] in result.stderr and "error:" not in result.stdout  # on stderr
    assert _snapshot(out) == {"old.txt": b"an earlier result"} and leftovers(tmp_path) == []


def test_a_save_that_fails_everywhere_says_so_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    _no_space_under(tmp_path, monkeypatch)
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["simulate", "--duration", "0.2", "--no-progress",
                                       "--no-plots", "--out", str(out)])
    assert result.exit_code == 1 and "Traceback" not in result.output
    lines = [line for line in result.output.splitlines() if line.startswith("error:")]
    assert len(lines) == 1
    assert lines[0].startswith(f"error: the samples were not written: {out}: No space left on "
                               "device; nor to a temporary directory: No space left on device")
    assert lines[0].endswith("make room or give another --out, and rerun")
    assert "nothing written" in result.output and not out.exists()
    assert not list(tmp_path.glob("wmm-*"))  # the directory made for the samples is removed


# --------------------------------------------------------------------------- crafted inputs
def _npy(shape: tuple, dtype: str, data: bytes) -> bytes:
    import io

    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": dtype, "fortran_order": False,
                                                  "shape": shape})
    return buffer.getvalue() + data


def _replace_member(saved: Path, name: str, content: bytes) -> Path:
    """``saved``'s results.npz with its array ``name`` replaced by raw .npy bytes."""
    out = saved.with_name(f"crafted-{name}")
    out.mkdir()
    with zipfile.ZipFile(saved / "results.npz") as old, \
            zipfile.ZipFile(out / "results.npz", "w") as new:
        for info in old.infolist():
            new.writestr(info.filename, content if info.filename == f"{name}.npy"
                         else old.read(info))
    return out


@pytest.mark.parametrize("name, shape, dtype, message", [
    ("t", (10 ** 13,), "<f8", "t claims shape (10000000000000,) (80000000000000 bytes) but "
     "holds 16 bytes"),
    ("q_pin", (10 ** 12, 9), "<f8", "q_pin claims shape (1000000000000, 9)"),
    ("t", (2,), [("a", "<f8")], "t has dtype [('a', '<f8')], expected numbers"),
    ("t", (2,), "<U3", "t has dtype <U3, expected numbers"),
])
def test_crafted_array_headers_are_refused_before_memory_is_given(saved, name, shape, dtype,
                                                                  message):
    item = np.dtype(dtype).itemsize
    crafted = _replace_member(saved, name, _npy(shape, dtype, b"\0" * 2 * item))
    with pytest.raises(wmm.InvalidArgumentError, match=r"is (inconsistent|not a wmm result)") \
            as info:
        wmm.Result.load(crafted)
    assert message in str(info.value)


def test_a_zip_member_claiming_more_than_deflate_can_give_is_refused(saved):
    out = saved.with_name("bomb")
    out.mkdir()
    with zipfile.ZipFile(saved / "results.npz") as old, \
            zipfile.ZipFile(out / "results.npz", "w", zipfile.ZIP_DEFLATED) as new:
        for info in old.infolist():
            new.writestr(info.filename, old.read(info))
    data = bytearray((out / "results.npz").read_bytes())
    first = data.index(b"PK\x01\x02")  # the first member's central directory entry
    data[first + 24:first + 28] = (0xFFFFFFF0).to_bytes(4, "little")  # its size, 4 GiB
    (out / "results.npz").write_bytes(bytes(data))
    with pytest.raises(wmm.InvalidArgumentError, match="claims 4294967280 bytes from"):
        wmm.Result.load(out)


def test_an_array_in_npy_format_2_0_is_read_as_numpy_reads_it(saved):
    """NumPy writes format 2.0 for a header too long for 1.0; its reader is the reference."""
    import io

    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, wmm.Result.load(saved).t, version=(2, 0))
    crafted = _replace_member(saved, "t", buffer.getvalue())
    with np.load(crafted / "results.npz") as archive, archive.zip.open("t.npy") as member:
        assert np.lib.format.read_magic(member) == (2, 0)
        reference = archive["t"]
    np.testing.assert_array_equal(wmm.Result.load(crafted).t, reference)


def test_an_array_in_an_unknown_npy_format_is_refused(saved):
    crafted = _replace_member(saved, "t", b"\x93NUMPY\x09\x00" + b"\0" * 64)
    with pytest.raises(wmm.InvalidArgumentError, match=r"is not a wmm result: t is a \.npy of "
                       r"version \(9, 0\)$"):
        wmm.Result.load(crafted)


def _with_summary(saved: Path, name: str, summary: dict | str) -> Path:
    out = saved.with_name(name)
    out.mkdir()
    (out / "results.npz").write_bytes((saved / "results.npz").read_bytes())
    (out / "summary.json").write_text(summary if isinstance(summary, str)
                                      else json.dumps(summary))
    return out


def test_a_summary_nested_200_000_deep_is_refused(saved):
    deep = _with_summary(saved, "deep", "[" * 200_000 + "]" * 200_000)
    with pytest.raises(wmm.InvalidArgumentError, match="nested too deeply"):
        wmm.Result.load(deep)
    deep_object = _with_summary(saved, "deep-object", '{"a": ' * 200_000 + "1"
                                + "}" * 200_000)
    with pytest.raises(wmm.InvalidArgumentError, match="nested too deeply"):
        wmm.Result.load(deep_object)


@pytest.mark.parametrize("change, message", [
    (lambda s: {**s, "tasks": "x"}, 'tasks is a string "x", expected a list of task objects'),
    (lambda s: {**s, "tasks": [1]}, "tasks[0] is a number 1, expected a task object"),
    (lambda s: {**s, "tasks": [{**s["tasks"][0], "rows": [0, 9]}]},
     "tasks[0].rows is a list, expected a list of row indices in [0, 5)"),
    (lambda s: {**s, "tasks": [{**s["tasks"][0], "slug": "../../x"}]},
     "tasks[0].slug is a string \"../../x\", expected a name of letters"),
    (lambda s: {**s, "tasks": [{**s["tasks"][0], "labels": ["a"]}]},
     "tasks[0].labels is a list, expected a list of 3 strings"),
    (lambda s: {**s, "labels": ["a", "b"]}, "labels is a list, expected a list of 5 strings"),
    (lambda s: {**s, "bounds": {"E": "small"}}, "bounds is an object, expected an object of "
     "numbers"),
    (lambda s: {**s, "status": 7}, "status is a number 7, expected one of completed"),
    (lambda s: {**s, "status": "abcdefghij" * 5}, 'status is a string "abcdefghijabcdefghij'
     'abcdefghijabcdef..., expected one of completed'),  # cut to 40 characters
    (lambda s: {**s, "tasks": [{**s["tasks"][0], "name": 3}]},
     "tasks[0].name is a number 3, expected a string"),
    (lambda s: {**s, "robot": ["paper"]}, "robot is a list, expected a string"),
    (lambda s: {**s, "motors": {"saturation_time": "long"}}, "motors is an object, expected"),
    (lambda s: {**s, "failed_at": "soon"}, 'failed_at is a string "soon", expected a number'),
])
def test_animate_refuses_a_summary_the_views_cannot_read(saved, tmp_path, change, message):
    summary = json.loads((saved / "summary.json").read_text())
    crafted = _with_summary(saved, "crafted", change(summary))
    result = CliRunner().invoke(main, ["animate", str(crafted), "--html",
                                       str(tmp_path / "a.html")])
    assert result.exit_code == 2, result.output
    assert "is not a wmm summary: " + message in result.output, result.output
    assert "Traceback" not in result.output and not (tmp_path / "a.html").exists()


def test_a_duration_whose_steps_cannot_be_counted_is_refused(tmp_path):
    result = CliRunner().invoke(main, ["simulate", "--duration", "1e308", "--no-progress",
                                       "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert ("Invalid value for --duration: 1e+308 s at dt = 0.001 s is more steps (inf) than "
            "the 9.01e+15 a run can count") in result.output
    assert not (tmp_path / "x").exists()


def test_metadata_json_cannot_hold_is_written_as_text_before_anything_is(robot, saved,
                                                                         tmp_path):
    """Objects become their repr, paths strings, NumPy scalars numbers; a cycle is refused
    before a file is written, and the old result stays."""
    result = _run(robot, 0.05)
    marker = object()
    meta = {**result.meta, "custom": {"object": marker, "path": Path("/a/b"),
                                      "float32": np.float32(0.5), "set": {3}, "flag": np.True_}}
    out = tmp_path / "meta"
    wmm.Result(result.t, result.q, result.nu, result.tau, result.x, result.xd, result.q_pin,
               meta, result.series).save(out, plots=False)
    custom = json.loads((out / "summary.json").read_text())["custom"]
    assert custom == {"object": repr(marker), "path": "/a/b", "float32": 0.5, "set": "{3}",
                      "flag": True}
    cyclic = {**result.meta}
    cyclic["self"] = cyclic
    before = _snapshot(saved)
    with pytest.raises(wmm.InvalidArgumentError, match="meta: contains itself"):
        wmm.Result(result.t, result.q, result.nu, result.tau, result.x, result.xd,
                   result.q_pin, cyclic, result.series).save(saved, plots=False)
    assert _snapshot(saved) == before and leftovers(tmp_path) == []


@pytest.mark.parametrize("make, kind", [
    (lambda: (lambda a: a.append(a) or a)([]), "list"),
    (lambda: (lambda d: d.update(d=d) or d)({}), "dict")])
def test_a_cycle_is_refused_naming_what_contains_itself(make, kind):
    from wmm.io.storage import strict_json

    with pytest.raises(wmm.InvalidArgumentError, match=rf"^meta: contains itself \(a {kind} "
                       r"inside itself\), which JSON cannot hold$"):
        strict_json({"custom": make()}, "meta")


def test_a_result_of_one_sample_is_saved_without_figures(saved, tmp_path):
    """Figures need two samples: a run stopped at t = 0 keeps its sample, with no figure."""
    good = wmm.Result.load(saved)
    first = wmm.Result(*(getattr(good, name)[:1] for name in
                         ("t", "q", "nu", "tau", "x", "xd", "q_pin")), good.meta,
                       {name: value[:1] for name, value in good.series.items()})
    first.save(tmp_path / "one")  # plots=True
    assert sorted(p.name for p in (tmp_path / "one").iterdir()) == ["results.npz",
                                                                     "summary.json"]
    assert wmm.Result.load(tmp_path / "one").t.tolist() == [0.0]


# --------------------------------------------------------------------------- a run that stopped
def _stopped(robot, saved: Path) -> wmm.Result:
    """The saved run as if it had stopped after 151 of its 201 samples: the rows after them
    NaN, as a partial record's unfilled rows are."""
    good = wmm.Result.load(saved)
    cut = lambda a: np.where(np.arange(a.shape[0]).reshape(-1, *[1] * (a.ndim - 1)) < 151,  # noqa: E731
                             a, np.nan)
    return wmm.Result(good.t, cut(good.q), cut(good.nu), cut(good.tau), cut(good.x),
                      cut(good.xd), cut(good.q_pin), {**good.meta, "status": "interrupted"},
                      {name: cut(value) for name, value in good.series.items()})


def test_the_summary_of_a_stopped_run_is_over_its_samples(robot, saved):
    good = wmm.Result.load(saved)
    stopped = _stopped(robot, saved)
    assert stopped.last_time == pytest.approx(good.t[150])
    for row, column in zip(stopped.summary(0.1), np.abs(good.error[:151]).T, strict=True):
        assert row.max == column.max() and row.final == column[-1]
        assert row.rms == pytest.approx(math.sqrt(np.mean(column ** 2)), rel=1e-15)
        assert row.max_after_transient == column[good.t[:151] >= 0.1].max()
    table = summary_table(stopped, 0.1)
    assert "nan" not in table
    assert table.splitlines()[-1] == ("(the run stopped (interrupted): its record ends at t = "
                                      "0.15 s, where 'final' is taken)")


def test_a_row_no_task_claims_is_in_metres():
    """Units come from the task that holds a row; a row none holds is in metres."""
    from wmm.io.record import Record

    x = np.ones((2, 2))
    meta = {"labels": ["a", "b"], "tasks": [{"name": "tilt", "rows": [0], "units": "rad"}]}
    record = Record(np.array([0.0, 1.0]), np.zeros((2, 4)), np.zeros((2, 2)), np.zeros((2, 2)),
                    x, np.zeros_like(x), np.zeros((2, 5)), meta=meta)
    assert [row.units for row in record.summary(0.0)] == ["rad", "m"]
    bare = Record(*(getattr(record, name) for name in ("t", "q", "nu", "tau", "x", "xd",
                                                       "q_pin")))
    assert [row.units for row in bare.summary(0.0)] == ["m", "m"]


def test_a_stopped_run_s_summary_json_holds_numbers(robot, saved, tmp_path):
    _stopped(robot, saved).save(tmp_path / "s", plots=False, transient=0.1)
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["final_time"] == pytest.approx(0.15)
    for row in summary["errors"]:
        assert all(isinstance(row[k], float) for k in ("max", "rms", "final",
                                                       "max_after_transient"))
    assert "final_time" in json.loads((saved / "summary.json").read_text())
    assert "final_time" not in wmm.Result.load(saved).meta  # recomputed at each save


def test_the_limit_report_of_a_stopped_run_is_over_its_samples(robot, saved):
    good, stopped = wmm.Result.load(saved), _stopped(robot, saved)
    for row, expected in zip(limit_usage(robot, stopped), limit_usage(robot, wmm.Result(
            good.t[:151], good.q[:151], good.nu[:151], good.tau[:151], good.x[:151],
            good.xd[:151], good.q_pin[:151], good.meta)), strict=True):
        np.testing.assert_equal(tuple(row), tuple(expected))
        assert math.isfinite(row.velocity)


# --------------------------------------------------------------------------- deferred signals
def test_deferred_signals_hold_a_signal_until_the_block_ends():
    heard = []

    def raising(signum, frame):
        heard.append(signum)
        raise wmm.exceptions.Terminated(signal.Signals(signum).name)

    previous = signal.signal(signal.SIGTERM, raising)
    ignored = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        steps = []
        with pytest.raises(wmm.exceptions.Terminated, match="SIGTERM"), deferred_signals():
            os.kill(os.getpid(), signal.SIGHUP)  # ignored: stays ignored
            os.kill(os.getpid(), signal.SIGTERM)
            for k in range(100_000):  # Python code the handler would otherwise stop at once
                steps.append(k)
            assert heard == [] and signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        assert len(steps) == 100_000 and heard == [signal.SIGTERM]
        assert signal.getsignal(signal.SIGTERM) is raising
        with deferred_signals():  # nothing held: nothing raised
            pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGHUP, ignored)


# --------------------------------------------------------------------------- signals, for real
_HOOK = '''
"""The child's own start-up hook: signal this process at the import of a top-level package,
or inside the initialisation of a C extension module (WMM_SIGNAL_AT = import:PACKAGE:SIG or
extension:MODULE:SIG)."""
import importlib.machinery
import os
import signal
import sys

kind, target, name = os.environ["WMM_SIGNAL_AT"].split(":")
fired = []


def fire(where):
    if not fired:
        fired.append(where)
        print(f"signalled at {kind} {where}", flush=True)
        os.kill(os.getpid(), getattr(signal, name))


initialising = []


def wrap(method):
    def wrapped(self, arg):
        initialising.append(getattr(arg, "name", None) or arg.__name__)
        try:
            return method(self, arg)
        finally:
            initialising.pop()
    return wrapped


def profile(frame, event, arg):
    """The first Python code the extension runs while it initialises."""
    where = frame.f_code.co_filename
    if event == "call" and initialising and initialising[-1] == target \\
            and where != __file__ and not where.startswith("<frozen"):  # not the loader's
        sys.setprofile(None)
        fire(initialising[-1])


class Finder:
    """Arms the signal when the import of the target (or of its top package) starts."""

    def find_spec(self, fullname, path, target_module=None):
        if fullname == target.partition(".")[0] and not fired:
            if kind == "import":
                fire(fullname)
            else:
                loader = importlib.machinery.ExtensionFileLoader
                loader.create_module = wrap(loader.create_module)
                loader.exec_module = wrap(loader.exec_module)
                sys.setprofile(profile)
        return None


sys.meta_path.insert(0, Finder())
'''


def _child(tmp_path: Path, args: list[str], signal_at: str | None = None,
           stage: str | None = None, script: str | None = None) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in ("WMM_SIGNAL_AT", STAGE_VARIABLE)}
    if signal_at is not None:
        hooks = tmp_path / "hooks"
        hooks.mkdir(exist_ok=True)
        (hooks / "sitecustomize.py").write_text(_HOOK)
        env["PYTHONPATH"] = os.pathsep.join([str(hooks), env.get("PYTHONPATH", "")])
        env["WMM_SIGNAL_AT"] = signal_at
    if stage is not None:
        env[STAGE_VARIABLE] = stage
    command = [sys.executable, "-c", script, *args] if script is not None else [WMM, *args]
    return subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=default_signals)


def _finish(child: subprocess.Popen) -> tuple[str, str]:
    """Wait for the child, its stdin left open (a line there would let a stage go on)."""
    child.wait(timeout=120)
    return child.stdout.read(), child.stderr.read()


def _error_lines(err: str) -> list[str]:
    assert "Traceback" not in err and "Fatal Python error" not in err, err
    return [line for line in err.splitlines() if line.strip()]


@pytest.mark.process
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_an_interrupt_while_wmm_starts_ends_in_one_line(tmp_path, sig):
    """Ctrl-C (or SIGTERM) during the import of Pinocchio, in the first second of the
    command: one line, nothing run."""
    child = _child(tmp_path, ["simulate", "--out", str(tmp_path / "run")],
                   signal_at=f"import:pinocchio:{sig}")
    out, err = child.communicate(timeout=120)
    assert "signalled at import pinocchio" in out
    name = "Ctrl-C" if sig == "SIGINT" else sig
    assert child.returncode == 1
    assert _error_lines(err) == [f"error: interrupted by {name} while wmm was starting; "
                                 "nothing was run"]
    assert not (tmp_path / "run").exists()


@pytest.mark.process
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signal_inside_matplotlib_s_initialisation_ends_the_command_in_one_line(tmp_path,
                                                                                   sig):
    """The signal lands in the Python code matplotlib's ft2font runs while it initialises
    (pybind11's enums); raised there, it failed the import and aborted the interpreter."""
    out = tmp_path / "run"
    child = _child(tmp_path, ["simulate", "--duration", "0.5", "--no-progress", "--out",
                              str(out)], signal_at=f"extension:matplotlib.ft2font:{sig}")
    stdout, err = child.communicate(timeout=120)
    assert "signalled at extension matplotlib.ft2font" in stdout
    assert child.returncode == 1, err
    name = "Ctrl-C" if sig == "SIGINT" else sig
    assert _error_lines(err) == [f"error: interrupted by {name} before any result was "
                                 f"written; {out} was left as it was before"]
    assert not out.exists()


_SAVE = textwrap.dedent('''
    import signal, sys
    import wmm
    from wmm.cli.options import on_signal as _on_signal

    signal.signal(signal.SIGTERM, _on_signal)
    result = wmm.Result.load(sys.argv[1])
    try:
        result.save(sys.argv[1])
    except KeyboardInterrupt as exc:
        print(f"interrupted by {exc}", file=sys.stderr)
        raise SystemExit(1)
''')


@pytest.mark.process
def test_a_signal_inside_the_figures_import_of_a_save_keeps_the_old_result(robot, tmp_path):
    """Result.save imports matplotlib itself when nothing did before: a SIGTERM inside its
    initialisation is held until the import is done, then ends the save, the old result
    whole."""
    out = tmp_path / "run"
    _run(robot).save(out, plots=False)
    before = _snapshot(out)
    child = _child(tmp_path, [str(out)], signal_at="extension:matplotlib.ft2font:SIGTERM",
                   script=_SAVE)
    stdout, err = child.communicate(timeout=120)
    assert "signalled at extension matplotlib.ft2font" in stdout
    assert child.returncode == 1 and _error_lines(err) == ["interrupted by SIGTERM"]
    assert _snapshot(out) == before and leftovers(tmp_path) == []


def _wait_for(process: subprocess.Popen, text: str) -> list[str]:
    lines = []
    for line in process.stdout:
        lines.append(line)
        if text in line:
            return lines
    raise AssertionError(f"{text!r} never appeared: {lines}")


@pytest.fixture(scope="module")
def earlier(tmp_path_factory) -> tuple[Path, dict[str, bytes]]:
    """A whole result with figures, of 1001 samples, to be replaced or kept."""
    out = tmp_path_factory.mktemp("earlier") / "run"
    result = CliRunner().invoke(main, ["simulate", "--duration", "1", "--no-progress", "--out",
                                       str(out)])
    assert result.exit_code == 0, result.output
    return out, _snapshot(out)


@pytest.mark.process
@pytest.mark.parametrize("stage, sig, replaced", [
    ("before-write", signal.SIGTERM, False), ("figures-import", signal.SIGINT, False),
    ("renamed", signal.SIGTERM, True), ("renamed", signal.SIGHUP, True)])
def test_a_signal_at_each_stage_of_saving_says_what_is_true(earlier, tmp_path, stage, sig,
                                                            replaced):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(earlier[0], out)
    child = _child(tmp_path, ["simulate", "--duration", "2", "--no-progress", "--out",
                              str(out)], stage=stage)
    _wait_for(child, f"wmm-test-stage: {stage}")
    child.send_signal(sig)
    _, err = _finish(child)
    assert child.returncode == 1
    name = "Ctrl-C" if sig == signal.SIGINT else sig.name
    if replaced:
        assert _error_lines(err) == [f"error: interrupted by {name} after writing {out}, which "
                                     "holds its new result whole"]
        result = wmm.Result.load(out)
        assert result.t.size == 2001 and result.completed
        assert {"paths.png", "errors_end_effector.png", "errors_platform.png",
                "torques.png"} <= {p.name for p in out.iterdir()}
    else:
        assert _error_lines(err) == [f"error: interrupted by {name} while writing a result "
                                     f"under {out}; that result directory was left as it was "
                                     "before"]
        assert _snapshot(out) == earlier[1]
    assert leftovers(tmp_path) == []
