"""Fleet replay: many bags, one output folder each, and a fleet summary of all their scores.

The bags run sequentially, in a local process pool (``jobs`` > 1) or on a ``dask.distributed``
cluster (``dask`` = a scheduler address, or ``"local"`` for a :class:`LocalCluster` on this
machine, bound to the loopback). Dask is an optional extra (``pip install .[fleet]``) and is
imported only when asked for.

Each bag is replayed by :func:`replay_one`, which never raises: a bag that is missing, a
directory, not MCAP, or that fails for any other reason gives a failed :class:`BagOutcome`
with the error text, and the other bags go on. A duplicate in the list is reported and not
replayed twice. The fleet summary (``fleet_summary.json`` and ``fleet_summary.txt`` in the
output folder) lists every bag in the order given: its scores, and the ``calibration`` and
``hindcast`` blocks of its summary when the replay wrote them.

On a cluster, the workers must see the bags and the output folder at the same paths (a
shared file system) and have bha_advisor installed. Every call to the cluster has a deadline
and a named error: the connection and its handshake, the first worker and the scheduler's
information ``connect_timeout_s`` (plus a second), each bag's result ``task_timeout_s``, the
close :data:`CLOSE_TIMEOUT_S`; a server that accepts and never answers is a
:class:`FleetError` naming it, not a wait for ever. A ``tls://`` address without the
client's certificates in the Dask configuration is refused by name before connecting.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from bha_advisor.bag.mcap_format import MAGIC
from bha_advisor.errors import BhaAdvisorError, ConfigError
from bha_advisor.io.atomic import OutputError, write_text
from bha_advisor.io.files import InputFileError, open_regular
from bha_advisor.text import printable

FLEET_JSON = "fleet_summary.json"
FLEET_TEXT = "fleet_summary.txt"
LOCAL = "local"  # --dask local: a LocalCluster on this machine
CONNECT_TIMEOUT_S = 5.0  # s: how long to try to reach a Dask scheduler before giving up
DEADLINE_GRACE_S = 1.0  # s beyond Dask's own timeout before a call that never returns is abandoned
TASK_TIMEOUT_S = 3600.0  # s: the longest wait for one bag's result on a cluster (a bag takes seconds)
CLOSE_TIMEOUT_S = 5.0  # s: closing the client
MAX_TIMEOUT_S = 7 * 24 * 3600.0  # s: a week; longer deadlines overflow the event loop's clock (time_t)


def timeout_problem(option: str, value: float) -> str:
    """Why ``value`` is not a deadline in seconds (``""``: it is one): finite, > 0, at most a week."""
    if not (math.isfinite(value) and 0.0 < value <= MAX_TIMEOUT_S):
        return f"{option}={value:g}: must be a number of seconds > 0 and at most {MAX_TIMEOUT_S:g} (a week)"
    return ""
TLS_KEYS = ("distributed.comm.tls.ca-file", "distributed.comm.tls.client.cert")  # a tls:// client's files
PARAMS_SUFFIX = "_params.yaml"  # a bag's own parameter file beside it: <stem>_params.yaml
BLOCKS = ("calibration", "hindcast")  # optional summary blocks copied into the fleet summary


class FleetError(BhaAdvisorError):
    """The fleet cannot run at all (bad engine choice, unreachable scheduler, Dask missing)."""


@dataclass(frozen=True)
class BagJob:
    """One bag to replay: the bag as given, its output folder and its parameter file."""

    bag: str
    out_dir: str
    params_path: str | None
    duplicate_of: str | None = None
    overrides: tuple[tuple[str, Any], ...] = ()  # parameters set over the file's (--calibration)
    calibration_state: str | None = None  # start the calibration from this state file


@dataclass(frozen=True)
class BagOutcome:
    """What became of one bag: its summary (as in its summary.json) or the error."""

    bag: str
    out_dir: str
    params_path: str | None
    ok: bool
    error: str | None = None
    summary: dict[str, Any] | None = None
    warnings: str = ""
    elapsed_s: float = 0.0
    cpu_s: float = 0.0  # CPU time of the replay in its worker (wall time minus waiting for a core)

    def row(self) -> dict[str, Any]:
        """The bag's entry of the fleet summary."""
        d: dict[str, Any] = {"bag": self.bag, "out_dir": self.out_dir, "params": self.params_path,
                             "ok": self.ok, "error": self.error, "elapsed_s": self.elapsed_s,
                             "cpu_s": self.cpu_s}
        s = self.summary or {}
        d["inputs"] = s.get("inputs")
        d["advisories"] = s.get("advisories")
        d["damage"] = s.get("damage")
        d["scores"] = s.get("scores", {})
        for name in BLOCKS:
            if name in s:
                d[name] = s[name]
        return d


@dataclass(frozen=True)
class FleetResult:
    """All outcomes in the order the bags were given, with the engine used."""

    outcomes: tuple[BagOutcome, ...]
    engine: str
    workers: int
    elapsed_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def failed(self) -> list[BagOutcome]:
        return [o for o in self.outcomes if not o.ok]

    @property
    def inputs(self) -> int:
        return sum(int((o.summary or {}).get("inputs") or 0) for o in self.outcomes)

    def to_json(self) -> dict[str, Any]:
        return {
            "engine": self.engine,
            "workers": self.workers,
            "bags": len(self.outcomes),
            "replayed": len(self.outcomes) - len(self.failed),
            "failed": len(self.failed),
            "inputs": self.inputs,
            "elapsed_s": self.elapsed_s,
            "results": [o.row() for o in self.outcomes],
        }

    def table(self) -> str:
        """The fleet summary as text: one line per bag, then its blocks and errors (names and
        messages through :func:`bha_advisor.text.printable`: one line each, no escapes)."""
        lines = [f"fleet replay: {len(self.outcomes)} bags, {len(self.failed)} failed, "
                 f"{self.inputs} input messages, engine {self.engine} ({self.workers} workers), "
                 f"{self.elapsed_s:.2f} s"]
        head = (f"{'bag':<28}{'result':<8}{'inputs':>8}{'advis.':>8}{'n':>4}{'measured':>10}"
                f"{'predicted':>10}{'MAE':>8}{'RMS':>8}{'bias':>8}   (all intervals, deg/30 m)")
        lines.append(head)
        for o in self.outcomes:
            name = printable(Path(o.bag).name)
            if not o.ok:
                lines.append(f"{name:<28}{'FAILED':<8}  {printable(o.error or '')}")
                continue
            s = o.summary or {}
            result = "damaged" if s.get("damage") else "ok"
            a = s.get("scores", {}).get("all")
            cells = "   - no scored interval"
            if a:
                cells = (f"{a['intervals']:>4}{a['mean_measured_deg_per_30m']:>10.3f}"
                         f"{a['mean_predicted_deg_per_30m']:>10.3f}{a['mae_deg_per_30m']:>8.3f}"
                         f"{a['rms_deg_per_30m']:>8.3f}{a['bias_deg_per_30m']:>+8.3f}")
            lines.append(f"{name:<28}{result:<8}{s.get('inputs', 0):>8}{s.get('advisories', 0):>8}{cells}")
            for section, sc in s.get("scores", {}).items():
                if section != "all":
                    lines.append(f"{'':<28}{section:<8}{'':>16}{sc['intervals']:>4}"
                                 f"{sc['mean_measured_deg_per_30m']:>10.3f}"
                                 f"{sc['mean_predicted_deg_per_30m']:>10.3f}{sc['mae_deg_per_30m']:>8.3f}"
                                 f"{sc['rms_deg_per_30m']:>8.3f}{sc['bias_deg_per_30m']:>+8.3f}")
            for block in BLOCKS:
                if block in s:
                    lines.append(f"{'':<28}{block}: {_flat(s[block])}")
            if s.get("damage"):
                lines.append(f"{'':<28}damage: {printable(str(s['damage']))}")
        return "\n".join(lines)


def _flat(value: Any, prefix: str = "") -> str:
    """The scalar leaves of a summary block as ``key=value`` (lists summarised by length)."""
    parts: list[str] = []

    def walk(v: Any, key: str) -> None:
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, f"{key}.{k}" if key else str(k))
        elif isinstance(v, list):
            if v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v) and len(v) <= 8:
                parts.append(f"{key}=[{', '.join(_num(x) for x in v)}]")
            else:
                parts.append(f"{key}=<{len(v)} items>")
        elif isinstance(v, float):
            parts.append(f"{key}={_num(v)}")
        else:
            parts.append(f"{key}={v}")

    walk(value, prefix)
    parts = [printable(p) for p in parts]
    return ", ".join(parts)


def _num(x: float) -> str:
    return f"{x:.4g}" if isinstance(x, float) and math.isfinite(x) else str(x)


def params_for_bag(bag: str | Path, explicit: str | None, default: str | Path) -> str:
    """The parameter file of a bag: ``explicit`` if given, else ``<stem>_params.yaml`` beside
    the bag if there is one, else ``default`` (the shipped parameters).

    Anything by that name beside the bag is its parameter file: one that is not a regular file
    (a FIFO, a folder) is then refused by name when read, never passed over for the defaults.
    """
    if explicit is not None:
        return explicit
    if not Path(bag).name:  # "/" or ".": nothing can be beside it by name
        return str(default)
    own = Path(bag).with_name(Path(bag).stem + PARAMS_SUFFIX)
    return str(own) if own.exists() else str(default)


def plan(bags: Sequence[str | Path], out_dir: str | Path, params: Callable[[str], str | None],
         overrides: Mapping[str, Any] | None = None, calibration_state: str | None = None) -> list[BagJob]:
    """One job per bag, in order: output folder ``out_dir/<stem>`` (``<stem>-2``... when two
    different bags share a stem); a bag given twice is marked as a duplicate of the first."""
    jobs: list[BagJob] = []
    seen: dict[str, str] = {}
    used: set[str] = {FLEET_JSON, FLEET_TEXT}
    for b in bags:
        bag = str(b)
        key = os.path.realpath(bag)
        if key in seen:
            jobs.append(BagJob(bag, "", None, duplicate_of=seen[key]))
            continue
        seen[key] = bag
        stem = Path(bag).stem.lstrip(".") or "bag"  # never ".", ".." or a hidden folder
        name, k = stem, 1
        while name in used:
            k += 1
            name = f"{stem}-{k}"
        used.add(name)
        jobs.append(BagJob(bag, str(Path(out_dir) / name), params(bag),
                           overrides=tuple(sorted((overrides or {}).items())),
                           calibration_state=calibration_state))
    return jobs


def _check_bag(bag: str) -> str | None:
    try:  # a FIFO or a device is refused by name, never waited on
        with open_regular(bag, "bag") as fh:
            head = fh.read(len(MAGIC))
    except InputFileError as exc:
        return f"{bag}: {exc.reason}"
    except OSError as exc:
        return f"{bag}: cannot be read: {exc.strerror}"
    if head != MAGIC:
        return f"{bag}: not an MCAP file (starts with {head[:8]!r}, not the MCAP magic)"
    return None


def replay_one(job: BagJob) -> BagOutcome:
    """Replay one bag into its folder; never raises (a failure is a failed outcome).

    Runs in a worker process: imports inside, warnings captured into the outcome.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    if job.duplicate_of is not None:
        return BagOutcome(job.bag, "", None, False,
                          f"{job.bag}: duplicate of {job.duplicate_of}, replayed once")
    problem = _check_bag(job.bag)
    if problem is not None:
        return BagOutcome(job.bag, job.out_dir, job.params_path, False, problem)
    warnings = io.StringIO()
    try:
        from bha_advisor.jobs.replay import replay
        from bha_advisor.params.table import read_params_file

        params = read_params_file(job.params_path) if job.params_path else {}
        params.update(job.overrides)
        result = replay(job.bag, job.out_dir, params, progress=False, stream=warnings,
                        calibration_state=job.calibration_state)
        summary = json.loads((Path(job.out_dir) / "summary.json").read_text(encoding="utf-8"))
        del result
    except BhaAdvisorError as exc:
        from bha_advisor.params.table import ParameterError

        msg = str(exc)
        if isinstance(exc, (ParameterError, ConfigError)) and str(job.params_path) not in msg:
            msg = f"{job.params_path}: {msg}"  # name the parameter file the error is in
        if job.bag not in msg:
            msg = f"{job.bag}: {msg}"
        return BagOutcome(job.bag, job.out_dir, job.params_path, False, msg,
                          warnings=warnings.getvalue(), elapsed_s=time.perf_counter() - t0)
    except Exception as exc:  # any other failure of one bag is reported, the fleet goes on
        return BagOutcome(job.bag, job.out_dir, job.params_path, False,
                          f"{job.bag}: {type(exc).__name__}: {exc}", warnings=warnings.getvalue(),
                          elapsed_s=time.perf_counter() - t0)
    return BagOutcome(job.bag, job.out_dir, job.params_path, True, summary=summary,
                      warnings=warnings.getvalue(), elapsed_s=time.perf_counter() - t0,
                      cpu_s=time.process_time() - c0)


def _run_sequential(jobs: list[BagJob]) -> list[BagOutcome]:
    return [replay_one(j) for j in jobs]


def _run_pool(jobs: list[BagJob], workers: int) -> list[BagOutcome]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn: a clean interpreter per worker (no forked threads or locks of the caller)
    ctx = multiprocessing.get_context("spawn")
    out: list[BagOutcome] = []
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(replay_one, j) for j in jobs]
        for j, f in zip(jobs, futures, strict=True):
            try:
                out.append(f.result())
            except Exception as exc:  # a worker died (e.g. killed): that bag fails, report it
                out.append(BagOutcome(j.bag, j.out_dir, j.params_path, False,
                                      f"{j.bag}: worker failed: {type(exc).__name__}: {exc}"))
    return out


T = TypeVar("T")


def _within(deadline_s: float, what: str, call: Callable[[], T]) -> T:
    """``call()`` with a deadline: its result, its exception, or a :class:`FleetError` naming
    ``what`` when it has not returned after ``deadline_s``.

    A Dask call that waits on a peer that accepted the connection but never answers has no
    timeout of its own (the handshake read waits for ever). The call runs in a daemon thread,
    left behind on a timeout: it holds a socket, never the process (the command exits).
    """
    box: list[Any] = []

    def run() -> None:
        try:
            box.append((True, call()))
        except BaseException as exc:  # handed to the caller's thread
            box.append((False, exc))

    th = threading.Thread(target=run, name=f"fleet: {what}", daemon=True)
    th.start()
    th.join(deadline_s)
    if not box:
        raise FleetError(f"{what}: no answer within {deadline_s:g} s")
    ok, value = box[0]
    if not ok:
        raise value
    result: T = value
    return result


def _check_tls(address: str) -> None:
    """A ``tls://`` address needs the client's certificates in the Dask configuration."""
    if not address.startswith("tls://"):
        return
    import dask.config

    missing = [key for key in TLS_KEYS if not dask.config.get(key, None)]
    if missing:
        names = ", ".join(missing)
        raise FleetError(f"--dask {address}: a tls:// scheduler needs the client's certificates; not set in "
                         f"the Dask configuration: {names} (e.g. DASK_DISTRIBUTED__COMM__TLS__CA_FILE)")


def _dask_client(address: str, workers: int, connect_timeout_s: float) -> tuple[Any, Any]:
    try:
        import dask.distributed
    except ImportError:
        raise FleetError("--dask needs the optional dask[distributed] package: "
                         "pip install 'bha_advisor[fleet]'") from None
    dd: Any = dask.distributed  # untyped library: its objects are Any here
    Client, LocalCluster = dd.Client, dd.LocalCluster
    if address == LOCAL:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        return Client(cluster), cluster
    _check_tls(address)
    deadline_s = connect_timeout_s + DEADLINE_GRACE_S
    where = f"the Dask scheduler at {address!r}"
    try:
        client = _within(deadline_s, f"{where} accepted the connection but", lambda: Client(
            address, timeout=connect_timeout_s))
    except (OSError, TimeoutError, ValueError) as exc:
        raise FleetError(f"cannot reach {where} within {connect_timeout_s:g} s: {type(exc).__name__}: "
                         f"{exc}") from None
    except FleetError:
        raise
    except Exception as exc:  # a TLS or protocol error of the library: named, never "unexpected"
        raise FleetError(f"cannot connect to {where}: {type(exc).__name__}: {exc}") from None
    try:  # a scheduler without workers would queue the bags for ever
        _within(deadline_s, f"{where} (waiting for a worker)",
                lambda: client.wait_for_workers(1, timeout=connect_timeout_s))
    except (OSError, TimeoutError, FleetError) as exc:
        _close_client(client)
        if isinstance(exc, FleetError):
            raise
        raise FleetError(f"{where} has no workers after {connect_timeout_s:g} s "
                         f"({type(exc).__name__})") from None
    return client, None


def _close_client(client: Any) -> None:
    """Close a client, bounded: a scheduler that stopped answering does not hold the command."""
    with contextlib.suppress(Exception):
        _within(CLOSE_TIMEOUT_S, "closing the Dask client", lambda: client.close(timeout=CLOSE_TIMEOUT_S))


def _run_dask(jobs: list[BagJob], client: Any, task_timeout_s: float = TASK_TIMEOUT_S) -> list[BagOutcome]:
    """Every bag as a task; each result awaited at most ``task_timeout_s`` after the one before.

    A task that gives no result in time fails its bag by name; the bags after it are cancelled
    and fail alike (a cluster that stopped answering would make each wait in turn).
    """
    futures = client.map(replay_one, jobs, pure=False)
    out: list[BagOutcome] = []
    stalled: str | None = None
    for j, f in zip(jobs, futures, strict=True):
        if stalled is not None:
            with contextlib.suppress(Exception):
                f.cancel()
            out.append(BagOutcome(j.bag, j.out_dir, j.params_path, False, f"{j.bag}: not run: {stalled}"))
            continue
        try:
            out.append(f.result(timeout=task_timeout_s))
        except TimeoutError:
            stalled = f"the Dask cluster gave no result for {j.bag} within {task_timeout_s:g} s"
            with contextlib.suppress(Exception):
                f.cancel()
            out.append(BagOutcome(j.bag, j.out_dir, j.params_path, False,
                                  f"{j.bag}: dask task gave no result within {task_timeout_s:g} s "
                                  "(--task-timeout)"))
        except Exception as exc:  # the worker died or the task was lost: that bag fails
            out.append(BagOutcome(j.bag, j.out_dir, j.params_path, False,
                                  f"{j.bag}: dask task failed: {type(exc).__name__}: {exc}"))
    return out


def run_fleet(
    bags: Sequence[str | Path],
    out_dir: str | Path,
    *,
    params: Callable[[str], str | None] = lambda _bag: None,
    jobs: int = 1,
    dask: str | None = None,
    client: Any = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    task_timeout_s: float = TASK_TIMEOUT_S,
    overrides: Mapping[str, Any] | None = None,
    calibration_state: str | None = None,
) -> FleetResult:
    """Replay every bag into ``out_dir/<stem>`` and write the fleet summary into ``out_dir``.

    Args:
        bags: The bags, in the order of the summary.
        out_dir: The fleet's output folder (created).
        params: The parameter file of a bag (None: the built-in defaults).
        jobs: Worker processes (local pool when > 1; Dask workers of ``dask="local"``).
        dask: A scheduler address (``tcp://host:port``) or ``"local"``.
        client: An existing ``dask.distributed.Client`` to use (overrides ``dask``).
        connect_timeout_s: How long to try to reach the scheduler (and to wait for its answer,
            its first worker and its scheduler information).
        task_timeout_s: How long to wait for each bag's result on a cluster.
        overrides: Parameters set over every bag's file (e.g. ``calibration.mode``).
        calibration_state: Start every bag's calibration from this state file.

    Raises:
        FleetError: bad ``jobs``, Dask asked for but not installed, or scheduler unreachable.
    """
    if jobs < 1:
        raise FleetError(f"jobs={jobs}: need at least 1 worker")
    for name, value in (("connect_timeout_s", connect_timeout_s), ("task_timeout_s", task_timeout_s)):
        if problem := timeout_problem(name, value):
            raise FleetError(problem)
    if not bags:
        raise FleetError("no bags given")
    t0 = time.perf_counter()
    out = Path(out_dir)
    plan_ = plan(bags, out, params, overrides, calibration_state)
    if client is None and dask is not None:
        client, cluster = _dask_client(dask, jobs, connect_timeout_s)
        try:
            workers = _workers(client, connect_timeout_s + DEADLINE_GRACE_S)
            outcomes = _run_dask(plan_, client, task_timeout_s)
        finally:
            _close_client(client)
            if cluster is not None:
                cluster.close()
        engine = f"dask {dask}"
    elif client is not None:
        workers = _workers(client, connect_timeout_s + DEADLINE_GRACE_S)
        outcomes = _run_dask(plan_, client, task_timeout_s)
        engine = "dask client"
    elif jobs > 1:
        workers = jobs
        outcomes = _run_pool(plan_, jobs)
        engine = "process pool"
    else:
        workers = 1
        outcomes = _run_sequential(plan_)
        engine = "sequential"
    result = FleetResult(tuple(outcomes), engine, workers, time.perf_counter() - t0)
    write_summary(result, out)
    return result


def _workers(client: Any, deadline_s: float) -> int:
    info = _within(deadline_s, "the Dask scheduler's information", client.scheduler_info)
    return len(info.get("workers", {}))


def write_summary(result: FleetResult, out_dir: Path) -> None:
    """Write ``fleet_summary.json`` and ``fleet_summary.txt`` (each atomically)."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_text(out_dir / FLEET_JSON, json.dumps(result.to_json(), indent=2, allow_nan=True))
        write_text(out_dir / FLEET_TEXT, result.table() + "\n")
    except OSError as exc:
        raise FleetError(f"{out_dir}: cannot write the fleet summary: {exc.strerror}") from None
    except OutputError as exc:
        raise FleetError(f"cannot write the fleet summary: {exc}") from None
