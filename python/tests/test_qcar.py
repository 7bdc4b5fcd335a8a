"""The Python package against the command line: the same study with the same arguments
gives the same numbers, bit for bit, and the same messages; runs stop on Ctrl-C and run
side by side from two threads.

The command line is ``$QCAR_BIN``, else the repository's target/release/qcar or
target/debug/qcar (whichever is newer).
"""

import csv
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import numpy as np
import pytest

import qcar

REPO = Path(__file__).resolve().parents[2]

# Many of these studies reach where the smooth tyre pulls on the road; the warning itself
# is tested on its own.
pytestmark = pytest.mark.filterwarnings("ignore::qcar.ModelWarning")

# Small studies, on the CPU engine so that both sides run the same code on any machine.
SWEEP = dict(nf=40, phi0=[0.05, 0.5], backend="cpu")
MAP = dict(nf=10, ny=6, ics=3, backend="cpu")
# `class_`: the command line's --class (a trailing _ stands for a Python keyword).
ROAD = dict(class_="C", speed="80km/h", distance=200, realizations=2, backend="cpu")


def qcar_bin() -> Path:
    if os.environ.get("QCAR_BIN"):
        return Path(os.environ["QCAR_BIN"])
    found = [p for p in (REPO / "target/release/qcar", REPO / "target/debug/qcar") if p.exists()]
    assert found, "no qcar binary: build it (cargo build --release) or set QCAR_BIN"
    return max(found, key=lambda p: p.stat().st_mtime)


def cli(*args, cwd=None):
    """Runs the command line; returns (exit status, stderr)."""
    done = subprocess.run(
        [str(qcar_bin()), *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )
    return done.returncode, done.stderr


def cli_flags(kwargs):
    """The command line's flags of Python keyword arguments (the package's own rule)."""
    return qcar._flags("?", dict(kwargs))


def error_line(stderr: str) -> str:
    """The CLI's error message: from its `error: ` to the usage or help lines."""
    # (Mesa's own complaints about XDG_RUNTIME_DIR are not the CLI's.)
    lines = [line for line in stderr.splitlines(True) if "XDG_RUNTIME_DIR" not in line]
    text = "".join(lines)
    text = text[text.index("error: ") + len("error: ") :]
    for cut in ("\n\nUsage:", "\n\nFor more information"):
        text = text.split(cut)[0]
    return text.rstrip()


def read_csv(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def assert_same_as_csv(result: qcar.Result, path: Path):
    """Every column of `result` equals the CSV's, bit for bit (NaN where a cell is empty,
    0 for -0 as the CSV writes it)."""
    header, body = read_csv(path)
    assert result.columns == header
    for j, name in enumerate(header):
        cells = [row[j] for row in body]
        column = result[name]
        assert column.shape == (len(cells),), name
        kind = column.dtype.kind
        if kind == "f":
            expected = np.array([float(c) if c else np.nan for c in cells], dtype=np.float64)
            nan = np.isnan(expected)
            assert np.array_equal(np.isnan(column), nan), name
            # Bit for bit, but for the sign of zero: the CSV writes -0 as 0 (+ 0.0 does too).
            assert np.array_equal(
                (column[~nan] + 0.0).view(np.uint64), expected[~nan].view(np.uint64)
            ), name
        elif kind == "i":
            assert column.tolist() == [int(c) for c in cells], name
        elif kind == "b":
            assert column.tolist() == [c == "true" for c in cells], name
        else:
            assert column.tolist() == cells, name


def test_a_sweep_is_the_clis_bit_for_bit(tmp_path):
    r = qcar.sweep(**SWEEP)
    status, err = cli("sweep", *cli_flags(SWEEP), "--out", "s", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "s.csv")
    assert_same_as_csv(r.jumps, tmp_path / "s_jumps.csv")
    assert r.rows == 2 * 2 * 40
    # With the branches the jumps leave and land on.
    args = dict(nf=30, phi0=[1.0], f_max=3, explain=True, backend="cpu")
    r = qcar.sweep(**args)
    status, err = cli("sweep", *cli_flags(args), "--out", "x", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r.branch, tmp_path / "x_branch.csv")
    assert_same_as_csv(r.events, tmp_path / "x_events.csv")
    assert r.jumps.rows == 2 and (r.events["kind"] == "fold").sum() >= 2


def test_a_map_is_the_clis_bit_for_bit(tmp_path):
    r = qcar.map(**MAP)
    status, err = cli("map", *cli_flags(MAP), "--out", "m", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "m_cells.csv")
    assert_same_as_csv(r.attractors, tmp_path / "m_attractors.csv")
    assert r.rows == 10 * 6


def test_a_road_study_is_the_clis_bit_for_bit(tmp_path):
    r = qcar.road(**ROAD)
    status, err = cli("road", *cli_flags(ROAD), "--out", "r", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "r_members.csv")
    assert_same_as_csv(r.summary, tmp_path / "r_summary.csv")


def test_fold_curves_are_the_clis_bit_for_bit(tmp_path):
    r = qcar.folds(phi0_min=0.3)
    status, err = cli("folds", "--phi0-min", "0.3", "--out", "f", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "f_curves.csv")
    assert_same_as_csv(r.cusps, tmp_path / "f_cusps.csv")
    # The paper's vehicle's one cusp, where its hysteresis wedge closes, at 0.4641 m.
    assert r.cusps.rows == 1 and abs(r.cusps["phi0_m"][0] - 0.46415) < 1e-4


def test_modes_and_strobes_are_the_clis(tmp_path):
    v = qcar.Vehicle(e_s=300, m_body=250)
    m = qcar.modes(v)
    done = subprocess.run(
        [str(qcar_bin()), "modes", "--csv", "--param", "e_s=300", "--param", "m_body=250"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    (tmp_path / "modes.csv").write_text(done.stdout)
    assert_same_as_csv(m, tmp_path / "modes.csv")
    assert m["mode"].tolist() == ["body", "wheel"]
    args = dict(f=0.8, phi0=1.0, y0=[[0, 0, 0, 0], [3, 0, 0, 0]], periods=300, skip=200)
    r = qcar.strobe(**args, backend="cpu")
    flags = ["--f", "0.8", "--phi0", "1.0", "--y0", "0,0,0,0", "--y0", "3,0,0,0"]
    flags += ["--periods", "300", "--skip", "200", "--backend", "cpu"]
    status, err = cli("strobe", *flags, "--out", "s", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "s.csv")
    # Points k = 200..300 of each member.
    assert r.rows == 2 * 101 and r["k"].min() == 200 and r["k"].max() == 300


def test_a_continuation_is_the_clis_bit_for_bit(tmp_path):
    args = dict(phi0=[0.5, 1.0], f_max=3)
    r = qcar.continuation(**args)
    status, err = cli("continue", *cli_flags(args), "--out", "c", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "c_branch.csv")
    assert_same_as_csv(r.events, tmp_path / "c_events.csv")
    assert not hasattr(r, "attractors")
    # The branch at 1 m folds twice (its hysteresis window), the one at 0.5 m too.
    assert (r.events["kind"] == "fold").sum() == 4
    # With the attractors of a multistart ensemble.
    args = dict(phi0=[1.0], f_max=3, from_attractors=[0.8], ics=6)
    r = qcar.continuation(**args)
    status, err = cli("continue", *cli_flags(args), "--out", "a", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "a_branch.csv")
    assert_same_as_csv(r.attractors, tmp_path / "a_attractors.csv")


def test_an_ensemble_is_the_clis_bit_for_bit(tmp_path):
    args = dict(nf=64, floquet=True, lyapunov=True, backend="cpu")
    r = qcar.ensemble(**args)
    flags = cli_flags(args) + ["--out", "e.csv", "--strobe-out", "s.csv"]
    status, err = cli("ensemble", *flags, cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "e.csv")
    assert_same_as_csv(r.strobe, tmp_path / "s.csv")
    assert r.rows == 64 and r["max_abs_mu"].dtype == np.float64
    # A softening spring: some members diverge, their tangent cells are empty (NaN here).
    v = qcar.Vehicle(e_s=-20000)
    args = dict(nf=8, phi0=1.0, floquet=True, backend="cpu")
    r = qcar.ensemble(v, **args)
    status, err = cli("ensemble", "--param", "e_s=-20000", *cli_flags(args), "--out", "d.csv",
                      cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "d.csv")
    diverged = r["status"] == "diverged"
    assert diverged.any() and np.isnan(r["max_abs_mu"][diverged]).all()
    assert np.isnan(r["diverged_in_period"][~diverged]).all()


def test_a_simulation_and_an_orbit_are_the_clis_bit_for_bit(tmp_path):
    args = dict(f=0.8, phi0=1.0, y0=[3, 0, 0, 0], periods=300, every=7)
    r = qcar.simulate(**args)
    flags = cli_flags(args) + ["--out", "t.csv", "--strobe-out", "s.csv"]
    status, err = cli("simulate", *flags, cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "t.csv")
    assert_same_as_csv(r.strobe, tmp_path / "s.csv")
    assert r.units["t_s"] == "s" and r.units["body_acc_m_s2"] == "m/s^2"
    assert r.strobe.rows == 301 and r.summary["status"].tolist() == ["ok"]
    # Started on the upper branch of the bistable window, it settles onto period 1.
    assert r.summary["period"].tolist() == [1.0]
    # The adaptive method: its rows at the same output times.
    d = qcar.simulate(method="dop853", rtol=1e-10, periods=20, every=40)
    status, err = cli("simulate", "--method", "dop853", "--rtol", "1e-10", "--periods", "20",
                      "--every", "40", "--out", "d.csv", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(d, tmp_path / "d.csv")
    # The orbit it settled onto, by Newton's method, and its multipliers.
    settled = [r.strobe[c][-1] for c in ("x1_m", "v1_m_s", "x2_m", "v2_m_s")]
    with pytest.warns(qcar.ModelWarning):  # at 1 m the smooth tyre pulls on the road
        o = qcar.orbit(f=0.8, phi0=1.0, y0=settled)
    flags = ["--f", "0.8", "--phi0", "1.0", "--y0", ",".join(qcar._text(v) for v in settled)]
    status, err = cli("orbit", *flags, "--out", "o.csv", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(o, tmp_path / "o.csv")
    assert o.rows == 1 and o["stable"].tolist() == [True] and o["residual"][0] < 1e-9
    # The settled state lies on the orbit: its fixed point, to the transient's tolerance.
    assert abs(o["x1_m"][0] - r.strobe["x1_m"][-1]) < 1e-3 * abs(o["x1_m"][0]) + 1e-6


def test_a_smooth_tyre_pulling_on_the_road_is_warned_of_as_the_cli_warns(tmp_path):
    args = dict(nf=40, phi0=[0.5], backend="cpu")
    for command, kwargs in (("sweep", args), ("map", MAP)):
        with pytest.warns(qcar.ModelWarning, match="exceeds the static wheel load") as caught:
            r = getattr(qcar, command)(**kwargs)
        status, err = cli(command, *cli_flags(kwargs), "--out", "s", "--no-plot", cwd=tmp_path)
        assert status == 0, err
        (line,) = [e for e in err.splitlines() if e.startswith("warning: ")]
        assert str(caught[0].message) == line[len("warning: "):].replace(
            "--contact unilateral", 'qcar.Vehicle(contact="unilateral")'), command
    assert (qcar.sweep(**args)["contact_lost_fraction"] > 0).any()
    # With lift-off: a note, no warning.
    v = qcar.Vehicle(contact="unilateral")
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", qcar.ModelWarning)
        r = qcar.sweep(v, **args)
    assert len(r.notes) == 1 and r.notes[0].startswith("lift-off: ")


def test_a_vehicle_of_its_own_reaches_the_study(tmp_path):
    v = qcar.Vehicle(m_body=300, e_s=250, contact="unilateral")
    assert v.m_body == 300.0 and v.contact == "unilateral"
    args = dict(nf=12, phi0=[0.1], backend="cpu")
    r = qcar.sweep(v, **args)
    flags = ["--param", "m_body=300", "--param", "e_s=250", "--contact", "unilateral"]
    status, err = cli("sweep", *flags, *cli_flags(args), "--out", "s", "--no-plot", cwd=tmp_path)
    assert status == 0, err
    assert_same_as_csv(r, tmp_path / "s.csv")
    # And one from a configuration file, as --config reads it.
    config = tmp_path / "car.toml"
    config.write_text("[vehicle]\nm_body = 300.0\ne_s = 250.0\ncontact = \"unilateral\"\n")
    assert qcar.Vehicle.from_toml(config).params == v.params


def test_columns_have_dtypes_shapes_and_units():
    r = qcar.sweep(**SWEEP)
    assert r["f_hz"].dtype == np.float64
    assert r["branch"].dtype == np.int64
    assert r["direction"].dtype.kind == "U"
    assert set(r["direction"].tolist()) == {"up", "down"}
    assert all(r[c].shape == (r.rows,) for c in r.columns)
    assert r.units["f_hz"] == "Hz" and r.units["amp_x1_m"] == "m"
    assert r.units["amp_body_acc_m_s2"] == "m/s^2" and r.units["branch"] == ""
    # The default frequencies are the command line's, from the vehicle's modes.
    d = qcar.sweep(nf=3, backend="cpu")
    assert d["f_hz"].min() == 0.3 and d["f_hz"].max() == 30.0
    pd = pytest.importorskip("pandas")
    frame = pd.DataFrame(r)
    assert list(frame.columns) == r.columns and len(frame) == r.rows
    assert frame["f_hz"].dtype == np.float64
    pl = pytest.importorskip("polars")
    frame = pl.DataFrame(r)
    assert frame.columns == r.columns and frame.height == r.rows
    assert frame["f_hz"].dtype == pl.Float64 and frame["direction"].dtype == pl.String


BAD = [
    ("sweep", dict(nf=0)),
    ("sweep", dict(phi0=[-1])),
    ("sweep", dict(f_min=40, f_max=30)),
    ("sweep", dict(f_min="12 parsecs")),
    ("sweep", dict(ics=-2)),
    ("sweep", dict(nf=5, nonsense=1)),
    ("sweep", dict(backend="tpu")),
    ("sweep", dict(threads=0)),
    ("sweep", dict(tol=2.0)),
    ("sweep", dict(seed=3)),
    ("map", dict(ny=0)),
    ("map", dict(nf=10, ny=10, ics=0)),
    ("basin", dict(f=-1)),
    ("road", dict(speed="80 furlongs")),
    ("road", dict(distance=-5)),
    ("simulate", dict(periods=0)),
    ("simulate", dict(rtol=1e-9)),
    ("simulate", dict(y0=[1, 2, 3])),
    ("orbit", dict(period=0)),
    ("orbit", dict(f=0)),
]


@pytest.mark.parametrize("command,kwargs", BAD)
def test_bad_input_raises_the_clis_message(tmp_path, monkeypatch, command, kwargs):
    (tmp_path / "py").mkdir()
    (tmp_path / "cli").mkdir()
    monkeypatch.chdir(tmp_path / "py")
    with pytest.raises(ValueError) as raised:
        getattr(qcar, command)(**kwargs)
    status, err = cli(command, *cli_flags(kwargs), cwd=tmp_path / "cli")
    assert status == 2, err
    assert str(raised.value) == error_line(err)
    assert list((tmp_path / "py").iterdir()) == [] and list((tmp_path / "cli").iterdir()) == []


def test_a_bad_vehicle_raises_the_clis_message(tmp_path):
    for params in (dict(m_body=-1), dict(mass=1), dict(k_t=float("nan"))):
        with pytest.raises(ValueError) as raised:
            qcar.Vehicle(**params)
        (name, value), = params.items()
        status, err = cli("params", "--param", f"{name}={qcar._text(value)}", cwd=tmp_path)
        assert status == 2, err
        assert str(raised.value) == error_line(err)


def test_file_flags_are_refused_by_name():
    for flag in ("out", "plot", "resume", "config", "out_"):
        with pytest.raises(TypeError, match=f"takes no {flag}="):
            qcar.sweep(**{flag: "x"})
    with pytest.raises(TypeError, match="a qcar.Vehicle"):
        qcar.sweep({"m_body": 300})
    # numpy scalars and arrays are values like any other.
    r = qcar.sweep(f=np.array([0.5, 2.0, 3]), phi0=np.array([0.05]), no_newton=np.True_)
    assert r.rows == 6 and r["f_hz"].min() == 0.5


def test_progress_is_reported_by_phase():
    seen = []
    qcar.map(**MAP, progress=lambda phase, done, total: seen.append((phase, done, total)))
    assert seen, "no progress reported"
    assert all(done <= total for _, done, total in seen if total)
    assert any(phase for phase, _, _ in seen)


def test_ctrl_c_stops_a_run_and_leaves_nothing(tmp_path):
    script = textwrap.dedent(
        """
        import os, signal, sys, threading, time, qcar
        sent = []
        def interrupt():
            sent.append(time.monotonic())
            os.kill(os.getpid(), signal.SIGINT)
        threading.Timer(1.5, interrupt).start()
        try:
            # The default map: minutes of work, stopped within seconds (its seeding,
            # transient and settling each look at the run's token).
            qcar.map(backend="cpu")
            print("finished")
        except KeyboardInterrupt:
            print("interrupted" if time.monotonic() - sent[0] < 20 else "late")
        # The next run goes on: the cancellation was that run's alone.
        r = qcar.sweep(nf=5, phi0=[0.05], backend="cpu")
        print("then", r.rows)
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.stdout.split() == ["interrupted", "then", "10"], done.stderr
    assert list(tmp_path.iterdir()) == []


def test_an_exception_in_the_progress_callback_stops_the_run():
    def fail(phase, done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        qcar.map(nf=80, ny=60, backend="cpu", progress=fail)


def test_two_threads_run_at_once_and_agree_with_one():
    alone = [qcar.sweep(**SWEEP), qcar.map(**MAP)]
    together = [None, None]

    def run(k):
        together[k] = qcar.sweep(**SWEEP) if k == 0 else qcar.map(**MAP)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(alone, together):
        assert b is not None and a.columns == b.columns
        for c in a.columns:
            assert np.array_equal(a[c], b[c], equal_nan=a[c].dtype.kind == "f"), c


def test_the_quickstart_draws_its_figure(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "quickstart.png"
    done = subprocess.run(
        [sys.executable, str(REPO / "python/examples/quickstart.py"), str(png)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "qcar.Result sweep: 1200 rows" in done.stdout
    # Hysteresis at 1 m: the up and down sweeps jump at different frequencies.
    assert "qcar.Result jumps: 0 rows" not in done.stdout
