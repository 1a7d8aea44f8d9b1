"""Fleet replay: sequential, process pool and a real Dask LocalCluster give the same outputs;
bad bags in the list are reported per bag while the rest complete; an unreachable scheduler
is one clear error."""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.jobs.fleet import (
    FLEET_JSON,
    FLEET_TEXT,
    BagOutcome,
    FleetError,
    FleetResult,
    params_for_bag,
    plan,
    run_fleet,
)

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
PARAMS_FILE = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
CLI = Path(sys.executable).with_name("bha-advisor")
BUNDLED = sorted(BAGS.glob("*.mcap"))  # every bundled bag (one of them damaged)


def _params(bag: str) -> str:
    return params_for_bag(bag, None, PARAMS_FILE)


def _not_mcap(tmp: Path) -> Path:
    p = tmp / "notes.mcap"
    p.write_text("this is not a bag\n")
    return p


def _summary(out_dir: str) -> dict[str, Any]:
    s: dict[str, Any] = json.loads((Path(out_dir) / "summary.json").read_text())
    s.pop("elapsed_s")  # the only field that depends on the run
    return s


def _same_outputs(a: FleetResult, b: FleetResult) -> None:
    assert [o.bag for o in a.outcomes] == [o.bag for o in b.outcomes]
    for x, y in zip(a.outcomes, b.outcomes, strict=True):
        assert (x.ok, x.error) == (y.ok, y.error), x.bag
        if x.ok:
            assert Path(x.out_dir).name == Path(y.out_dir).name
            assert (Path(x.out_dir) / "advisories.mcap").read_bytes() == \
                (Path(y.out_dir) / "advisories.mcap").read_bytes(), x.bag
            assert _summary(x.out_dir) == _summary(y.out_dir), x.bag


@pytest.fixture(scope="module")
def sequential(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], FleetResult]:
    tmp = tmp_path_factory.mktemp("seq")
    bags = [*BUNDLED, _not_mcap(tmp)]
    return bags, run_fleet(bags, tmp / "out", params=_params)


@pytest.mark.slow
def test_sequential_fleet_reports_every_bag(sequential: tuple[list[Path], FleetResult]) -> None:
    bags, res = sequential
    by_name = {Path(o.bag).name: o for o in res.outcomes}
    assert [o.bag for o in res.outcomes] == [str(b) for b in bags]
    assert not by_name["notes.mcap"].ok and "not an MCAP file" in str(by_name["notes.mcap"].error)
    damaged = by_name["damaged.mcap"]
    assert damaged.ok and damaged.summary is not None
    assert "unreadable from byte offset" in damaged.summary["damage"]
    assert "unreadable from byte offset" in damaged.warnings
    for name in ("synthetic.mcap", "volve_f9a_12in.mcap", "volve_f9a_8in.mcap"):
        o = by_name[name]
        assert o.ok and o.summary is not None and o.summary["damage"] is None
        assert o.summary["scores"]["all"]["intervals"] > 0
    # the bags were replayed with their own parameter files, a bag without one with the package's
    assert by_name["volve_f9a_8in.mcap"].params_path == str(BAGS / "volve_f9a_8in_params.yaml")
    assert by_name["synthetic.mcap"].params_path == str(BAGS / "synthetic_params.yaml")
    assert by_name["damaged.mcap"].params_path == str(PARAMS_FILE)
    fleet = json.loads((Path(res.outcomes[0].out_dir).parent / FLEET_JSON).read_text())
    assert fleet["bags"] == len(bags) and fleet["failed"] == 1 and fleet["replayed"] == len(bags) - 1
    assert fleet["inputs"] == sum(o.summary["inputs"] for o in res.outcomes if o.summary)
    rows = {Path(r["bag"]).name: r for r in fleet["results"]}
    for name, o in by_name.items():
        if o.ok:  # every row carries its bag's scores and calibration/hindcast blocks, as written
            written = json.loads((Path(o.out_dir) / "summary.json").read_text())
            assert rows[name]["scores"] == written["scores"]
            for block in ("calibration", "hindcast"):
                assert rows[name].get(block) == written.get(block), (name, block)
    text = (Path(res.outcomes[0].out_dir).parent / FLEET_TEXT).read_text()
    assert "notes.mcap" in text and "FAILED" in text and "damaged" in text


@pytest.mark.slow
def test_dask_local_cluster_equals_sequential(sequential: tuple[list[Path], FleetResult],
                                              tmp_path: Path) -> None:
    from dask.distributed import Client, LocalCluster

    bags, seq = sequential
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        res = run_fleet(bags, tmp_path / "out", params=_params, client=client)
    assert res.workers == 2 and res.engine == "dask client"
    _same_outputs(seq, res)


@pytest.mark.slow
def test_process_pool_equals_sequential_and_reports_bad_paths(tmp_path: Path) -> None:
    syn = BAGS / "synthetic.mcap"
    folder = tmp_path / "a_folder"
    folder.mkdir()
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)  # opening it would block until a writer comes: must be refused, not hang
    bags = [syn, tmp_path / "missing.mcap", folder, Path(str(syn)), _not_mcap(tmp_path),
            BAGS / "volve_f9a_8in.mcap", fifo]
    seq = run_fleet(bags, tmp_path / "seq", params=_params)
    pool = run_fleet(bags, tmp_path / "pool", params=_params, jobs=2)
    assert pool.engine == "process pool" and pool.workers == 2
    _same_outputs(seq, pool)
    errors = [o.error for o in pool.outcomes]
    assert errors[0] is None and errors[5] is None
    assert "no such file" in str(errors[1])
    assert "is a directory" in str(errors[2])
    assert "duplicate of" in str(errors[3])
    assert "not an MCAP file" in str(errors[4])
    assert "not a regular file" in str(errors[6])
    assert sorted(p.name for p in (tmp_path / "pool").iterdir()) == [  # nothing for the bad ones
        FLEET_JSON, FLEET_TEXT, "synthetic", "volve_f9a_8in"]


def test_a_bag_whose_own_parameters_are_bad_fails_alone(tmp_path: Path) -> None:
    bad = tmp_path / "well_b.mcap"
    bad.write_bytes((BAGS / "synthetic.mcap").read_bytes())
    (tmp_path / "well_b_params.yaml").write_text("bha_advisor:\n  ros__parameters:\n    assembly:\n"
                                                 "      length_m: -3.0\n")
    good = tmp_path / "well_a.mcap"
    good.write_bytes((BAGS / "synthetic.mcap").read_bytes())
    res = run_fleet([good, bad], tmp_path / "out", params=_params, jobs=2)
    assert res.outcomes[0].ok and not res.outcomes[1].ok
    assert res.outcomes[1].params_path == str(tmp_path / "well_b_params.yaml")
    err = str(res.outcomes[1].error)
    assert err.startswith(f"{bad}: {tmp_path / 'well_b_params.yaml'}: ") and "length_m" in err
    assert (tmp_path / "out" / "well_a" / "advisories.mcap").read_bytes() == \
        (Path(run_fleet([good], tmp_path / "ref", params=_params).outcomes[0].out_dir)
         / "advisories.mcap").read_bytes()


HANG_BOUND_S = 120.0  # s: a call that gives no result by then hangs (the timeouts under test are 1-2 s)
T = TypeVar("T")


def bounded(call: Callable[[], T]) -> T:
    """``call()`` on a thread: its result, or its exception raised here; a failure naming the hang
    if it gives neither within HANG_BOUND_S."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = call()
        except BaseException as exc:  # handed to the caller below
            box["error"] = exc

    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(HANG_BOUND_S)
    assert not th.is_alive(), f"no result within {HANG_BOUND_S:g} s: a hang"
    if "error" in box:
        raise box["error"]
    return box["value"]  # type: ignore[no-any-return]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
    return port


def test_unreachable_scheduler_is_one_clear_error(tmp_path: Path) -> None:
    res = subprocess.run(  # a hang fails at HANG_BOUND_S; "within 1 s" says the connect timeout ended it
        [str(CLI), "replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / "o"),
         "--dask", f"tcp://127.0.0.1:{_free_port()}", "--connect-timeout", "1"],
        capture_output=True, text=True, timeout=HANG_BOUND_S, check=False)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "cannot reach the Dask scheduler" in res.stderr and "within 1 s" in res.stderr
    assert not (tmp_path / "o").exists()


def test_scheduler_without_workers_is_an_error_not_a_hang(tmp_path: Path) -> None:
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster, pytest.raises(FleetError, match="has no workers"):
        run_fleet([BAGS / "synthetic.mcap"], tmp_path, dask=cluster.scheduler_address, connect_timeout_s=1.0)


def test_dask_not_installed_is_a_clear_error(tmp_path: Path) -> None:
    code = ("import sys; sys.modules['dask'] = None; sys.modules['dask.distributed'] = None\n"
            "from bha_advisor.cli import main\n"
            f"sys.exit(main(['replay', {str(BAGS / 'synthetic.mcap')!r}, '--out', {str(tmp_path)!r},"
            " '--dask', 'local']))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         check=False)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "needs the optional dask[distributed] package" in res.stderr


@pytest.mark.slow
def test_cli_fleet_exit_status_and_summary(tmp_path: Path) -> None:
    ok = subprocess.run([str(CLI), "replay", str(BAGS / "synthetic.mcap"), str(BAGS / "volve_f9a_12in.mcap"),
                         "--out", str(tmp_path / "ok"), "--json"],
                        capture_output=True, text=True, timeout=120, check=False)
    assert ok.returncode == 0, ok.stderr
    summary = json.loads(ok.stdout)
    assert summary["failed"] == 0 and summary["engine"] == "sequential"
    assert [Path(r["out_dir"]).name for r in summary["results"]] == ["synthetic", "volve_f9a_12in"]
    assert summary == json.loads((tmp_path / "ok" / FLEET_JSON).read_text())
    bad = subprocess.run([str(CLI), "replay", str(BAGS / "synthetic.mcap"), str(tmp_path / "gone.mcap"),
                          "--out", str(tmp_path / "bad")],
                         capture_output=True, text=True, timeout=120, check=False)
    assert bad.returncode == 1 and "Traceback" not in bad.stderr
    assert "gone.mcap: no such file" in bad.stderr and "gone.mcap" in bad.stdout
    assert (tmp_path / "bad" / "synthetic" / "summary.json").is_file()
    rr = subprocess.run([str(CLI), "replay", str(BAGS / "synthetic.mcap"), str(BAGS / "damaged.mcap"),
                         "--out", str(tmp_path / "rr"), "--rerun", str(tmp_path / "x.rrd")],
                        capture_output=True, text=True, timeout=60, check=False)
    assert rr.returncode == 2 and "--rerun writes one recording" in rr.stderr
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    one = subprocess.run([str(CLI), "replay", str(fifo), "--out", str(tmp_path / "f")],
                         capture_output=True, text=True, timeout=60, check=False)
    assert one.returncode == 2 and "not a regular file" in one.stderr and "Traceback" not in one.stderr
    jobs = subprocess.run([str(CLI), "replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / "j"),
                           "--jobs", "0"], capture_output=True, text=True, timeout=60, check=False)
    assert jobs.returncode == 2 and "--jobs" in jobs.stderr


def test_fleet_table_shows_calibration_and_hindcast_blocks(tmp_path: Path) -> None:
    summary = {"inputs": 10, "advisories": 3, "damage": None, "scores": {},
               "calibration": {"steering_gain": 0.81234, "n_updates": 4},
               "hindcast": {"mae_deg_per_30m": 0.5}}
    outcome = BagOutcome("w.mcap", str(tmp_path / "w"), None, True, summary=summary)
    res = FleetResult((outcome,), "sequential", 1)
    text = res.table()
    assert "calibration: steering_gain=0.8123, n_updates=4" in text
    assert "hindcast: mae_deg_per_30m=0.5" in text
    row = res.to_json()["results"][0]
    assert row["calibration"] == summary["calibration"] and row["hindcast"] == summary["hindcast"]


names = st.text(alphabet="ab/._", min_size=1, max_size=6).map(lambda s: s.strip("/") or "a")


@settings(max_examples=200, deadline=None)
@given(st.lists(names, min_size=1, max_size=12))
def test_plan_gives_distinct_folders_and_marks_duplicates(bags: list[str]) -> None:
    jobs = plan(bags, "/out", lambda b: None)
    assert [j.bag for j in jobs] == bags
    real = [os.path.realpath(b) for b in bags]
    firsts = [j for j, r in zip(jobs, real, strict=True) if j.duplicate_of is None]
    assert len(firsts) == len(set(real))  # exactly one job per distinct file
    assert len({j.out_dir for j in firsts}) == len(firsts)  # no two bags share a folder
    assert all(Path(j.out_dir).parent == Path("/out") and not Path(j.out_dir).name.startswith(".")
               and Path(j.out_dir).name not in (FLEET_JSON, FLEET_TEXT) for j in firsts)
    for j, r in zip(jobs, real, strict=True):
        if j.duplicate_of is not None:
            assert os.path.realpath(j.duplicate_of) == r and j.out_dir == ""


def test_cli_fleet_with_online_calibration_equals_single_replays(tmp_path: Path) -> None:
    bags = [BAGS / "synthetic.mcap", BAGS / "volve_f9a_8in.mcap"]
    fleet = subprocess.run([str(CLI), "replay", *map(str, bags), "--out", str(tmp_path / "fleet"),
                            "--calibration", "online", "--jobs", "2", "--json"],
                           capture_output=True, text=True, timeout=300, check=False)
    assert fleet.returncode == 0, fleet.stderr
    rows = json.loads(fleet.stdout)["results"]
    for bag, row in zip(bags, rows, strict=True):
        single = subprocess.run([str(CLI), "replay", str(bag), "--out", str(tmp_path / bag.stem),
                                 "--calibration", "online"],
                                capture_output=True, text=True, timeout=300, check=False)
        assert single.returncode == 0, single.stderr
        want = _summary(str(tmp_path / bag.stem))
        assert _summary(row["out_dir"]) == want
        assert (Path(row["out_dir"]) / "advisories.mcap").read_bytes() == \
            (tmp_path / bag.stem / "advisories.mcap").read_bytes()
        assert want["calibration"]["mode"] == "online" and "hindcast" in want
        assert json.loads(json.dumps(row["calibration"])) == json.loads(
            json.dumps(want["calibration"]).replace("NaN", "null"))
    text = (tmp_path / "fleet" / FLEET_TEXT).read_text()
    assert text.count("calibration: mode=online") == 2 and text.count("hindcast: intervals=") == 2


class _SilentServer:
    """A real listening socket on loopback that accepts every connection and never answers."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.held: list[socket.socket] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            self.held.append(conn)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        for c in self.held:
            c.close()
        self.sock.close()


def test_a_scheduler_that_accepts_and_never_answers_is_a_named_error(tmp_path: Path) -> None:
    srv = _SilentServer()
    try:
        with pytest.raises(FleetError, match=r"accepted the connection but: no answer within 2 s"):
            bounded(lambda: run_fleet([BAGS / "synthetic.mcap"], tmp_path / "o",
                                      dask=f"tcp://127.0.0.1:{srv.port}", connect_timeout_s=1.0))
        assert srv.held  # the connection was made: the wait was on the answer
        res = subprocess.run(
            [str(CLI), "replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / "c"),
             "--dask", f"tcp://127.0.0.1:{srv.port}", "--connect-timeout", "1"],
            capture_output=True, text=True, timeout=60, check=False)
    finally:
        srv.close()
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "no answer within 2 s" in res.stderr
    assert not (tmp_path / "c").exists()


def test_tls_without_certificates_is_refused_by_name(tmp_path: Path) -> None:
    srv = _SilentServer()
    try:
        res = subprocess.run(
            [str(CLI), "replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / "t"),
             "--dask", f"tls://127.0.0.1:{srv.port}", "--connect-timeout", "1"],
            capture_output=True, text=True, timeout=60, check=False)
    finally:
        srv.close()
    assert res.returncode == 2 and "Traceback" not in res.stderr and "unexpected" not in res.stderr
    assert "a tls:// scheduler needs the client's certificates" in res.stderr, res.stderr
    assert "distributed.comm.tls.ca-file" in res.stderr and not srv.held


def test_a_task_without_result_in_time_fails_its_bag_and_cancels_the_rest(tmp_path: Path) -> None:
    from dask.distributed import Client, Event, LocalCluster

    with LocalCluster(n_workers=1, processes=False, protocol="tcp", threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        gate = Event("never-set", client=client)
        client.submit(gate.wait, pure=False)  # the only worker thread is held: the bags queue behind
        res = bounded(lambda: run_fleet([BAGS / "synthetic.mcap", BAGS / "volve_f9a_12in.mcap"], tmp_path,
                                        client=client, task_timeout_s=1.0))
        gate.set()
    first, second = res.outcomes
    assert not first.ok and "dask task gave no result within 1 s" in (first.error or "")
    assert not second.ok and "not run: the Dask cluster gave no result for" in (second.error or "")


@pytest.mark.parametrize("value", [0.0, -1.0, 7 * 24 * 3600.0 + 1.0, 1e308, math.inf, math.nan])
@pytest.mark.parametrize("name", ["connect_timeout_s", "task_timeout_s"])
def test_timeouts_must_be_positive_and_at_most_a_week(tmp_path: Path, name: str, value: float) -> None:
    with pytest.raises(FleetError, match=name):
        run_fleet([BAGS / "synthetic.mcap"], tmp_path, **{name: value})


@pytest.mark.parametrize("option", ["--connect-timeout", "--task-timeout"])
def test_a_deadline_beyond_a_week_is_refused_by_name_before_connecting(tmp_path: Path, option: str) -> None:
    srv = _SilentServer()
    try:
        res = subprocess.run(
            [str(CLI), "replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / "o"),
             "--dask", f"tcp://127.0.0.1:{srv.port}", option, "1e308"],
            capture_output=True, text=True, timeout=60, check=False)
    finally:
        srv.close()
    assert not srv.held  # refused before connecting
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert f"{option}=1e+308" in res.stderr and "a week" in res.stderr and "Overflow" not in res.stderr
    assert not (tmp_path / "o").exists()
