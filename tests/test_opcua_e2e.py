"""End to end on real processes: ``opcua-serve`` a bag -> the OPC UA bridge -> the advisor node.

Real OPC UA (asyncua, TCP on loopback) between the simulator and the bridge, real DDS between
the bridge, the node and this test. The advisories must equal those of the offline replay of
the same inputs (the simulator's writes assembled offline), to the rules of ``test_wits_e2e``.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from bha_advisor_msgs.msg import Advisory, SteeringCommand, SurveyStation, WeightOnBit
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosutil import PARAMS_FILE, Harness, start_node, stop_node

from bha_advisor.bag.bags import BagWriter, read_all
from bha_advisor.jobs.replay import replay
from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.params.table import params_from_yaml
from bha_advisor.rig.opcua_map import load_map
from bha_advisor.rig.opcua_sim import Faults, build_writes, expected_samples
from bha_advisor.rig.wits_sim import samples_from_bag
from bha_advisor.ros.opcua_bridge import DIAGNOSTIC_NAME
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
BRIDGE_EXE = Path(sys.executable).with_name("bha_advisor_opcua_bridge")
BAG = REPO / "bags" / "synthetic.mcap"
RATE = 1000.0  # as test_wits_e2e: 10 h of drilling in 36 s
FAULTS = Faults(nan_every=11, bad_type_every=17, bad_status_every=23, seed=5)
HOLD_S = "30.0"  # s: a main value waits for its companions however loaded the machine
NS = 1_000_000_000
CATCH_UP_S = 300.0  # s the bridge and the node get to work through what the server sent (a bound)
SERVE_TIMEOUT_S = 300.0  # s: each server (re)start takes seconds on a loaded machine


def _ns(t: Any) -> int:
    return int(t.sec) * NS + int(t.nanosec)


def _key(a: Any) -> tuple[int, int, int]:
    return _ns(a.wob_stamp), _ns(a.force_stamp), _ns(a.survey_stamp)


@pytest.fixture
def own_domain(monkeypatch: pytest.MonkeyPatch) -> None:
    """A ROS domain outside the suite's 1-100, so that no other test run's topics mix in."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(101 + os.getpid() % 131))


def _free_port() -> int:
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = int(probe.getsockname()[1])
    probe.close()
    return port


def _fault_args(f: Faults) -> list[str]:
    out = []
    for name in ("nan_every", "bad_type_every", "bad_status_every", "restart_every"):
        if getattr(f, name):
            out += [f"--{name.replace('_', '-')}", str(getattr(f, name))]
    if f.remove_node:
        out += ["--remove-node", f.remove_node]
    return [*out, "--seed", str(f.seed)]


def _bridge(url: str, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen([str(BRIDGE_EXE), "--ros-args", "-p", f"opcua.url:={url}",
                             "-p", "opcua.reconnect_min_s:=0.1", "-p", "opcua.reconnect_max_s:=0.5",
                             "-p", "qos.input_depth:=10000", "-p", f"opcua.hold_s:={HOLD_S}",
                             "-p", "opcua.publishing_interval_ms:=20.0", "-p", "opcua.watchdog_s:=20.0",
                             *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _serve(bag: Path, url: str, rate: float, faults: Faults) -> subprocess.Popen[str]:
    return subprocess.Popen([str(CLI), "opcua-serve", str(bag), "--url", url, "--rate", str(rate),
                             *_fault_args(faults)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _diag_values(diags: list[DiagnosticArray]) -> dict[str, str]:
    for arr in reversed(diags):
        for st in arr.status:
            if st.name == DIAGNOSTIC_NAME:
                return {kv.key: kv.value for kv in st.values} | {"<message>": st.message}
    return {}


@pytest.mark.slow
@pytest.mark.parametrize("faults", [Faults(), FAULTS], ids=["clean", "faults"])
def test_opcua_serve_bridge_node_equals_offline_replay(tmp_path: Path, faults: Faults,
                                                      own_domain: None) -> None:
    """Tolerances as test_wits_e2e: every matched advisory equal to the offline one (build
    rate, tilt, recommended force, overgauge to rel 1e-12; status and mask equal); at least
    95 % of the offline advisories seen live; the last advisories equal. The inputs the bridge
    published: every survey and at least 99 % of the WOB and steering samples, each equal to
    its offline sample. With faults: the NaN, wrong-type and bad-status values refused by field
    on /diagnostics, their samples as offline (NaN companions, no sample without its main value).
    """
    params = params_from_yaml(PARAMS_FILE)
    opcua_map = load_map()
    force_max_n = float(params["actuator.force_max_n"])
    writes = build_writes(samples_from_bag(BAG), opcua_map, force_max_n, faults)
    expected = expected_samples(writes, opcua_map, force_max_n)
    inputs_bag = tmp_path / "opcua_inputs.mcap"
    with BagWriter(inputs_bag) as w:
        for s in sorted(expected, key=lambda s: s.stamp_ns):
            type_name, d = sample_to_dict(s)
            w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
    replay(inputs_bag, tmp_path / "offline", params, progress=False)
    offline_msgs, _ = read_all(tmp_path / "offline" / "advisories.mcap")
    offline = {_key(d): d for d in (m.decode() for m in offline_msgs)}

    url = f"opc.tcp://127.0.0.1:{_free_port()}/bha_advisor/rig"
    node = start_node("-p", "qos.advisory_depth:=100000")
    h = Harness("opcua_e2e_harness")
    deep = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
    live: list[Advisory] = []
    got: dict[str, list[Any]] = {"wob": [], "steer": [], "survey": []}
    h.node.create_subscription(Advisory, "advisory", live.append, deep)
    h.node.create_subscription(WeightOnBit, "wob", got["wob"].append, QoSProfile(depth=100000))
    h.node.create_subscription(SteeringCommand, "rss_command", got["steer"].append, QoSProfile(depth=100000))
    h.node.create_subscription(SurveyStation, "survey", got["survey"].append, deep)
    # The bridge first (it retries the connection), so that every DDS subscription is matched
    # before the first value; the simulator waits until the bridge monitors every variable.
    bridge = _bridge(url)
    serve: subprocess.Popen[str] | None = None
    try:
        assert h.wait_for(lambda: bool(live), 20.0)  # the node is up (its latched first advisory)
        for topic in ("/wob", "/rss_command", "/survey"):
            assert h.wait_for(lambda t=topic: h.node.count_publishers(t) >= 1  # type: ignore[misc]
                              and h.node.count_subscribers(t) >= 2, 20.0), topic
        h.spin_for(1.0)
        serve = _serve(BAG, url, RATE, faults)
        end = time.monotonic() + SERVE_TIMEOUT_S
        while serve.poll() is None and time.monotonic() < end:
            h.spin_for(0.1)
        serve_out, serve_err = serve.communicate(timeout=10)
        assert serve.returncode == 0, serve_out + serve_err
        # The bridge and the node may be far behind the server on a loaded machine: wait until
        # this test has every sample the bridge counts as published and the node has advised
        # on the last inputs.
        last = _key(offline_msgs[-1].decode())

        def caught_up() -> bool:
            st = _diag_values(h.diagnostics)
            return (all(int(st.get(f"published.{name}", "-1")) == len(got[kind])
                        for kind, name in (("wob", "wob"), ("steer", "steering"), ("survey", "survey")))
                    and bool(live) and _key(live[-1]) == last)

        h.wait_for(caught_up, CATCH_UP_S)
        diag = _diag_values(h.diagnostics)
    finally:
        h.close()
        if serve is not None and serve.poll() is None:
            serve.kill()
        code_b, out_b = stop_node(bridge, signal.SIGINT)
        code, out = stop_node(node, signal.SIGINT)
    assert code == 0, out
    assert code_b == 0, out_b
    assert "Traceback" not in out_b and "Traceback" not in serve_err

    # The inputs, as the bridge published them.
    by_stamp = {(type(s).__name__, s.stamp_ns): s for s in expected}
    kinds = {"wob": WobSample, "steer": SteeringSample, "survey": SurveySample}
    for kind, msgs in got.items():
        n_expected = sum(1 for s in expected if isinstance(s, kinds[kind]))
        need = n_expected if kind == "survey" else 0.99 * n_expected
        assert len(msgs) >= need, (kind, len(msgs), n_expected,
                                    {k: diag[k] for k in ("published.wob", "values", "sessions")})
        assert len({_ns(m.header.stamp) for m in msgs}) == len(msgs), kind  # none twice
        for msg in msgs:
            s = by_stamp[(kinds[kind].__name__, _ns(msg.header.stamp))]
            for name in type(s).__dataclass_fields__:
                if name not in ("stamp_ns", "stamp_problem"):
                    x, y = getattr(msg, name), getattr(s, name)
                    assert (math.isnan(x) and math.isnan(y)) or x == y, (kind, name, x, y)
    refused = sum(int(v) for k, v in diag.items() if k.startswith("refused."))
    assert int(diag["published.wob"]) == len(got["wob"]), diag
    assert diag["sessions"] == "1" and diag["reconnects"] == "0", diag  # one subscription throughout
    if faults.nan_every:  # a wrong type and a bad status are always refused (a NaN: unless optional)
        n_faults = sum(1 for w in writes if isinstance(w.value, str) or not w.good)
        assert refused >= n_faults > 0, (refused, n_faults, diag)
        assert any(w in diag["last_refusal"] for w in ("not a finite", "wrong type", "BadSensorFailure",
                                                         "BadWaitingForInitialData")), diag

    # The advisories, matched by the stamps of the inputs they used (test_wits_e2e's rules).
    matched = [a for a in live if _key(a) in offline]
    assert len(matched) >= 0.95 * len(offline), (len(matched), len(offline), len(live))
    for a in matched:
        o = offline[_key(a)]
        for f in ("build_rate_deg_per_30m", "bit_tilt_rad", "recommended_force_n", "overgauge"):
            x, y = getattr(a, f), getattr(o, f)
            assert (math.isnan(x) and math.isnan(y)) or abs(x - y) <= 1e-12 * abs(y), (f, x, y)
        assert a.status == o.status and a.validity_mask == o.validity_mask
    assert _key(live[-1]) == _key(offline_msgs[-1].decode())


def _small_bag(path: Path, n: int) -> Path:
    """A bag of n WOB and n steering samples, 1 s apart, and a survey every 10 s."""
    t0 = 1_800_000_000 * NS
    with BagWriter(path) as w:
        for k in range(n):
            for s in (WobSample(t0 + k * NS, 1e5 + 10.0 * k, 1000.0 + 0.01 * k),
                      SteeringSample(t0 + k * NS + NS // 2, 1000.0 + k, 0.1 * (k % 7))):
                type_name, d = sample_to_dict(s)
                w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
            if k % 10 == 0:
                type_name, d = sample_to_dict(SurveySample(t0 + k * NS + 1, 1000.0 + k, 0.1, 1.0))
                w.write(INPUT_TOPICS[type_name], type_name, d, t0 + k * NS + 1)
    return path


@pytest.mark.slow
def test_opcua_bridge_survives_a_server_restart_and_a_missing_node(tmp_path: Path, own_domain: None) -> None:
    """The simulator lacks the toolface variable and restarts once: the bridge reports the
    missing node on /diagnostics (naming it and the server's status), publishes steering with
    a NaN toolface, reconnects after the restart, and publishes every sample's main value as
    written, none twice, with no traceback."""
    bag = _small_bag(tmp_path / "small.mcap", 120)
    faults = Faults(restart_every=150, remove_node="toolface")
    opcua_map = load_map()
    writes = build_writes(samples_from_bag(bag), opcua_map, 7500.0, faults)
    expected = expected_samples(writes, opcua_map, 7500.0, absent=frozenset({"toolface"}))
    url = f"opc.tcp://127.0.0.1:{_free_port()}/bha_advisor/rig"
    h = Harness("opcua_restart_harness")
    got: dict[str, list[Any]] = {"wob": [], "steer": []}
    h.node.create_subscription(WeightOnBit, "wob", got["wob"].append, QoSProfile(depth=10000))
    h.node.create_subscription(SteeringCommand, "rss_command", got["steer"].append, QoSProfile(depth=10000))
    bridge = _bridge(url)
    serve: subprocess.Popen[str] | None = None
    try:
        for topic in ("/wob", "/rss_command"):
            assert h.wait_for(lambda t=topic: h.node.count_publishers(t) >= 1, 20.0), topic  # type: ignore[misc]
        h.spin_for(1.0)
        serve = _serve(bag, url, 20.0, faults)
        end = time.monotonic() + SERVE_TIMEOUT_S
        while serve.poll() is None and time.monotonic() < end:
            h.spin_for(0.1)
        serve_out, serve_err = serve.communicate(timeout=10)
        assert serve.returncode == 0, serve_out + serve_err
        assert h.wait_for(lambda: "sessions" in _diag_values(h.diagnostics), 10.0)
        diag = _diag_values(h.diagnostics)
        messages = [st.message for arr in h.diagnostics for st in arr.status if st.name == DIAGNOSTIC_NAME]
    finally:
        h.close()
        if serve is not None and serve.poll() is None:
            serve.kill()
        code_b, out_b = stop_node(bridge, signal.SIGINT)
    assert code_b == 0 and "Traceback" not in out_b, out_b
    assert "restarting the server" in serve_err
    assert int(diag["sessions"]) >= 2 and int(diag["reconnects"]) >= 1, diag
    missing = diag["missing.toolface"]
    assert "BadNodeIdUnknown" in missing and "ns=2;s=Rig.RSS.Toolface" in missing, diag
    assert any(m.startswith("connected; missing nodes: toolface") for m in messages), messages
    want = {"wob": {s.stamp_ns: s.wob_n for s in expected if isinstance(s, WobSample)},
            "steer": {s.stamp_ns: s.force_n for s in expected if isinstance(s, SteeringSample)}}
    for kind, msgs in got.items():
        stamps = [_ns(m.header.stamp) for m in msgs]
        assert len(set(stamps)) == len(stamps), kind  # none twice, across the restart too
        assert len(msgs) >= 0.95 * len(want[kind]), (kind, len(msgs), len(want[kind]))
        assert max(stamps) == max(want[kind]), kind  # the samples after the restart came
        for m, t in zip(msgs, stamps, strict=True):
            assert (m.wob_n if kind == "wob" else m.force_n) == want[kind][t], (kind, t)
    assert all(math.isnan(m.toolface_rad) for m in got["steer"])


def test_bridge_refuses_bad_settings_by_name(tmp_path: Path) -> None:
    bad_map = tmp_path / "map.yaml"
    bad_map.write_text('nodes:\n  wob: {node: "ns=2;s=W", unit: TONNES}\n', encoding="utf-8")
    for args, words in ((["-p", "opcua.security:=Basic128Rsa15"], "opcua.security"),
                        (["-p", f"opcua.map_file:={bad_map}"], "unknown unit for wob"),
                        (["-p", "opcua.security:=Basic256Sha256"], "opcua.certificate"),
                        (["-p", "opcua.url:=http://127.0.0.1/"], "opcua.url"),
                        (["-p", "opcua.ulr:=opc.tcp://10.0.0.5:4840/"], "did you mean opcua.url?")):
        proc = subprocess.run([str(BRIDGE_EXE), "--ros-args", *args], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2, (args, proc.stderr)
        assert words in proc.stderr and "Traceback" not in proc.stderr, (args, proc.stderr)


def test_opcua_serve_refuses_bad_options_in_one_line(tmp_path: Path) -> None:
    for args, words in ((["--remove-node", "weight"], "--remove-node weight"),
                        (["--url", "http://127.0.0.1:4840/"], "--url"),
                        (["--rate", "0"], "--rate"),
                        (["--nan-every", "-1"], "--nan-every")):
        proc = subprocess.run([str(CLI), "opcua-serve", str(BAG), *args], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2, (args, proc.stderr)
        assert words in proc.stderr and "Traceback" not in proc.stderr, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def _certificate(folder: Path, name: str, uri: str, server: bool) -> tuple[Path, Path]:
    """A self-signed application certificate (DER) and its key (PEM), by asyncua's cert_gen."""
    from asyncua.crypto import cert_gen
    from cryptography import x509
    from cryptography.hazmat.primitives.serialization import Encoding
    from cryptography.x509.oid import ExtendedKeyUsageOID

    key = cert_gen.generate_private_key()
    cert = cert_gen.generate_self_signed_app_certificate(
        key, name, {"organizationName": "bha_advisor tests"},
        [x509.UniformResourceIdentifier(uri), x509.DNSName(socket.gethostname()), x509.DNSName("localhost")],
        [ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH])
    cert_path, key_path = folder / f"{name}.der", folder / f"{name}_key.pem"
    cert_path.write_bytes(cert.public_bytes(Encoding.DER))
    key_path.write_bytes(cert_gen.dump_private_key_as_pem(key))
    return cert_path, key_path


@pytest.mark.slow
def test_opcua_bridge_over_basic256sha256(tmp_path: Path, own_domain: None) -> None:
    """A simulator that offers Basic256Sha256 (sign and encrypt) only; the bridge with its own
    certificate gets every sample through it."""
    bag = _small_bag(tmp_path / "small.mcap", 40)
    server_cert, server_key = _certificate(tmp_path, "server", "urn:freeopcua:python:server", True)
    client_cert, client_key = _certificate(tmp_path, "client", "urn:example.org:FreeOpcUa:opcua-asyncio",
                                           False)
    url = f"opc.tcp://127.0.0.1:{_free_port()}/bha_advisor/rig"
    h = Harness("opcua_security_harness")
    got: list[Any] = []
    h.node.create_subscription(WeightOnBit, "wob", got.append, QoSProfile(depth=10000))
    bridge = _bridge(url, "-p", "opcua.security:=Basic256Sha256", "-p", f"opcua.certificate:={client_cert}",
                     "-p", f"opcua.private_key:={client_key}")
    serve: subprocess.Popen[str] | None = None
    try:
        assert h.wait_for(lambda: h.node.count_publishers("/wob") >= 1, 20.0)
        h.spin_for(1.0)
        serve = subprocess.Popen([str(CLI), "opcua-serve", str(bag), "--url", url, "--rate", "20",
                                  "--certificate", str(server_cert), "--private-key", str(server_key)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        end = time.monotonic() + SERVE_TIMEOUT_S
        while serve.poll() is None and time.monotonic() < end:
            h.spin_for(0.1)
        serve_out, serve_err = serve.communicate(timeout=10)
        assert serve.returncode == 0, serve_out + serve_err
        assert h.wait_for(lambda: len(got) >= 40, 10.0), len(got)
        assert h.wait_for(lambda: "sessions" in _diag_values(h.diagnostics), 10.0)
        diag = _diag_values(h.diagnostics)
    finally:
        h.close()
        if serve is not None and serve.poll() is None:
            serve.kill()
        code_b, out_b = stop_node(bridge, signal.SIGINT)
    assert code_b == 0 and "Traceback" not in out_b, out_b
    assert diag["security"] == "Basic256Sha256" and diag["published.wob"] == "40", diag
    assert sorted(_ns(m.header.stamp) for m in got) == [1_800_000_000 * NS + k * NS for k in range(40)]
