"""Interruption-safe results: a real `c4drake simulate` interrupted (SIGINT, SIGTERM) at many
points leaves a complete set or a set marked partial that lists its files, never a mix of two
runs, never a stray temporary file; the output folder is checked and locked before the run."""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from c4drake import cli, io
from c4drake.commands.simulate import FILES
from c4drake.errors import InputError

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
RAMP = DIAGRAMS / "paper_circle_ramp_in.yaml"


def test_atomic_path_leaves_the_previous_file_when_the_write_is_interrupted(tmp_path):
    target = tmp_path / "result.csv"
    target.write_text("previous run\n")
    with pytest.raises(KeyboardInterrupt), io.atomic_path(target) as tmp:
        tmp.write_text("half of the new")
        raise KeyboardInterrupt
    assert target.read_text() == "previous run\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.csv"]
    with io.atomic_path(target) as tmp:
        tmp.write_text("new run\n")
        assert target.read_text() == "previous run\n"           # not visible before the end
    assert target.read_text() == "new run\n" and len(list(tmp_path.iterdir())) == 1


def _simulate(out, *extra):
    return subprocess.Popen([sys.executable, "-m", "c4drake.cli", "simulate", str(RAMP),
                             "--duration", "2", "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _interrupted_run(out, trigger, delay, signum):
    """Run into `out`; `delay` s after the first stderr line containing `trigger`, send
    `signum`. Returns (exit status, stderr)."""
    process = _simulate(out)
    seen, lines = threading.Event(), []

    def read():
        for line in process.stderr:
            lines.append(line)
            if trigger in line:
                seen.set()
        seen.set()

    reader = threading.Thread(target=read)
    reader.start()
    if seen.wait(120) and delay:
        threading.Event().wait(delay)
    if process.poll() is None:
        process.send_signal(signum)
    process.stdout.read()
    process.wait(120)
    reader.join(120)
    return process.returncode, "".join(lines)


def _files(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def _classify(out, old, new, status, stderr):
    """The outcome of one interrupted run, after checking everything it must satisfy."""
    assert sorted(os.listdir(out.parent)) == ["out"], os.listdir(out.parent)  # nothing stray
    files = _files(out)
    assert not [name for name in files if name.startswith(".")]
    if files == old:
        assert status == 130
        return "previous set kept"
    summary = json.loads(files["summary.json"])
    assert sorted(summary["files"]) == sorted(files)        # the list is exactly the folder
    data = np.load(out / "result.npz")                      # the data files are always there
    assert {"result.npz", "result.csv", "result_events.csv", "timing.json"} <= set(files)
    if summary["partial"] and summary["message"].startswith("interrupted at t = "):
        # stopped during the integration: the samples so far, consistently in every file
        assert status == 130 and bool(data["partial"])
        assert data["t"][-1] == summary["duration"] < 2.0
        assert len(np.loadtxt(out / "result.csv", delimiter=",", skiprows=1,
                              usecols=0, ndmin=1)) == len(data["t"])
        for name in set(files) & set(old) - {"result_events.csv", "result_slack_events.csv"}:
            assert files[name] != old[name], name            # nothing of the previous run
        outcome = "partial run"
    else:
        # the run had ended: each file is the complete run's, bit for bit
        for name in set(files) - {"timing.json", "summary.json"}:
            assert files[name] == new[name], name
        if summary["partial"]:
            assert status == 130 and "not written: " in summary["message"]
            missing = summary["message"].split("not written: ")[1].split(", ")
            assert sorted(missing + summary["files"]) == sorted(FILES)
            outcome = f"partial set of {len(summary['files'])} files"
        else:
            # finished, or stopped after its results (130, or killed by the signal on exit)
            assert sorted(files) == sorted(FILES) and status in (0, 130, -2, -15)
            outcome = "complete set"
    if summary["partial"]:
        assert f"written (partial) in {out}: {', '.join(summary['files'])}" in stderr
    return outcome


def test_interrupting_a_real_simulate_leaves_a_complete_or_a_marked_partial_set(tmp_path):
    """12 runs of `c4drake simulate --duration 2` with plots, each into a folder holding a
    previous run's complete set, interrupted by SIGINT or SIGTERM: 3 during the integration,
    9 at delays from 0 to 1.6 s after the progress report's 100 % (the writing takes about
    1.5 s on an idle machine, more under load)."""
    old_dir, new_dir = tmp_path / "old" / "out", tmp_path / "new" / "out"
    references = [_simulate(old_dir, "--duration", "1"), _simulate(new_dir)]
    assert [(p.communicate(timeout=120), p.returncode)[1] for p in references] == [0, 0]
    old, new = _files(old_dir), _files(new_dir)
    assert sorted(new) == sorted(FILES) and old["result.npz"] != new["result.npz"]
    cases = ([("t = 0 /", 0.02 * k) for k in range(3)]
             + [("100.0%", 0.2 * k) for k in range(9)])

    def trial(k):
        out = tmp_path / f"trial{k}" / "out"
        shutil.copytree(old_dir, out)
        trigger, delay = cases[k]
        status, stderr = _interrupted_run(out, trigger, delay,
                                          (signal.SIGINT, signal.SIGTERM)[k % 2])
        assert "Traceback" not in stderr, stderr
        return _classify(out, old, new, status, stderr)

    with ThreadPoolExecutor(2) as pool:
        outcomes = list(pool.map(trial, range(len(cases))))
    counts = {kind: outcomes.count(kind) for kind in set(outcomes)}
    print(f"outcomes of {len(cases)} interruptions: {counts}")
    assert counts.get("partial run", 0) >= 1
    assert sum(v for kind, v in counts.items() if kind.startswith("partial set")) >= 1


def test_sigterm_during_the_integration_is_handled_as_ctrl_c(tmp_path):
    out = tmp_path / "out"
    status, stderr = _interrupted_run(out, "t = 0 /", 0.0, signal.SIGTERM)
    assert status == 130 and "(SIGTERM)" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["partial"] and summary["message"].startswith("interrupted at t = ")
    assert summary["message"].endswith(" s (SIGTERM)")       # not "interrupted … interrupted"
    assert sorted(summary["files"]) == sorted(p.name for p in out.iterdir())


def test_a_rerun_replaces_the_previous_set_without_mixing(tmp_path):
    out = tmp_path / "out"
    base = ["simulate", str(RAMP), "--out", str(out), "--no-progress", "--duration", "0.2"]
    assert cli.main(base) == 0
    assert cli.main(base + ["--no-plots"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == sorted(summary["files"])
    assert "tensions.png" not in summary["files"]            # the previous run's plot is gone
    assert sorted(os.listdir(tmp_path)) == ["out"]


def test_an_out_holding_other_files_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    from c4drake.run import simulation
    monkeypatch.setattr(simulation, "simulate", lambda *a, **k: pytest.fail("ran"))
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert cli.main(["simulate", str(RAMP), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err and "notes.txt" in err
    assert (out / "notes.txt").read_text() == "mine"


def test_a_second_run_on_the_same_out_is_refused_with_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    with io.locked(out):
        for argv in (["simulate", str(RAMP), "--no-progress"], ["statics"],
                     ["workspace", str(RAMP)], ["gains", str(RAMP)]):
            assert cli.main(argv + ["--out", str(out)]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "another c4drake run is writing there" in err
        assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == []                # the lock file is removed too
    with io.locked(out):                                     # and can be taken again
        pass


COMMANDS = {  # command line without the destination, the function that does the work
    "simulate": (["simulate", str(RAMP), "--no-progress", "--out"], "c4drake.run.simulation.simulate"),
    "statics": (["statics", "--out"], "c4drake.paper.statics_report.circle_study"),
    "workspace": (["workspace", str(RAMP), "--out"], "c4drake.studies.workspace.feasible_map"),
    "gains": (["gains", str(RAMP), "--out"], "c4drake.studies.gain_sweep.gain_sweep"),
    "certify": (["certify", str(RAMP), "--out"], "c4drake.studies.certify.certify"),
    "diagram": (["diagram", str(RAMP), "--out"], "c4drake.build.build_closed_loop"),
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
@pytest.mark.parametrize("where", ["a file", "under a file", "not writable"])
def test_a_bad_destination_is_one_line_before_any_work(name, where, tmp_path, monkeypatch,
                                                       capsys):
    argv, work = COMMANDS[name]
    monkeypatch.setattr(work, lambda *a, **k: pytest.fail("the work ran"))
    option = argv[-1]
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    folder = tmp_path / "folder"
    folder.mkdir()
    if where == "a file":
        target = plain
    elif where == "under a file":
        target = plain / "sub" / "out"
    else:
        target = folder / "out"
        real = os.access
        monkeypatch.setattr(io.os, "access", lambda p, mode: real(p, mode)
                            and Path(p) != folder)             # as if not root
    assert cli.main(argv + [str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"c4drake {name}: error: {option} '{target}': ")
    assert plain.read_text() == "x" and list(folder.iterdir()) == []


def test_check_destination_accepts_new_and_existing_folders(tmp_path):
    io.check_destination(tmp_path / "a" / "b")
    io.check_destination(tmp_path)
    io.check_destination(tmp_path / "x.svg", "-o", folder=False)
    with pytest.raises(InputError, match="is a folder, not a file"):
        io.check_destination(tmp_path, "-o", folder=False)
