"""The advisor node in-process: real rclpy, real DDS, each test with its own context."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosutil import PARAMS_FILE, Harness

from bha_advisor.errors import ConfigError
from bha_advisor.params.table import (
    ASSEMBLY_REQUIRED,
    ParameterError,
    build_from_params,
    read_params_file,
)
from bha_advisor.ros.node import AdvisorNode, ros_parameter_arguments
from bha_advisor.twin.advisor import AdvisoryFlag

INC = math.pi / 8
# /rosout as rclpy publishes it (transient local, depth 1000): a late subscriber gets what was logged.
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def rig() -> Iterator[tuple[Harness, AdvisorNode]]:
    h = Harness()
    node = AdvisorNode(context=h.context, parameter_overrides=[
        Parameter("advisor.target_build_rate_deg_per_30m", value=0.15)])
    h.add(node)
    yield h, node
    node.destroy_node()
    h.close()


def test_initial_advisory_is_latched_and_says_why(rig: tuple[Harness, AdvisorNode]) -> None:
    h, _ = rig
    adv = h.wait_advisory(lambda a: True)
    assert adv.status == 2 and adv.validity_mask & AdvisoryFlag.NO_PREDICTION
    assert math.isnan(adv.build_rate_deg_per_30m)
    assert any("wob never received" in r for r in adv.reasons)


def test_advisory_matches_model(rig: tuple[Harness, AdvisorNode]) -> None:
    h, _ = rig
    h.wait_subscribers()
    h.send_wob(1.0, 150e3)
    h.send_steer(1.1, 4e3)
    h.send_survey(1.2, 1500.0, INC, 2.0)
    adv = h.wait_advisory(lambda a: a.force_n == 4e3 and a.survey_md_m == 1500.0)
    model, _ = build_from_params({})
    p = model.predict(150e3, 4e3, INC)
    assert adv.status == 0 and adv.validity_mask == 0
    assert adv.build_rate_deg_per_30m == p.build_rate_deg_per_30m
    assert adv.dls_deg_per_100ft == p.dls_deg_per_100ft and adv.bit_tilt_rad == p.bit_tilt_rad
    assert adv.recommended_force_n == pytest.approx(model.steer(150e3, INC, 0.15).force_n, rel=1e-12)
    assert adv.wob_stamp.sec == 1 and adv.survey_stamp.nanosec == 200_000_000
    assert adv.wob_age_s == pytest.approx(0.2) and adv.formulation == "consistent"
    assert h.wait_for(lambda: any(d.status[0].level == b"\x00" for d in h.diagnostics))


def test_runtime_parameter_change_accepted_and_rejected(rig: tuple[Harness, AdvisorNode]) -> None:
    h, node = rig
    h.wait_subscribers()
    h.send_wob(1.0, 150e3)
    h.send_survey(1.2, 1500.0, INC)
    before = h.wait_advisory(lambda a: a.survey_md_m == 1500.0)
    ok = node.set_parameters([Parameter("model.formulation", value="thesis")])[0]
    assert ok.successful
    after = h.wait_advisory(lambda a: a.formulation == "thesis")
    thesis, _ = build_from_params({"model.formulation": "thesis"})
    assert after.build_rate_deg_per_30m == thesis.predict(150e3, 0.0, INC).build_rate_deg_per_30m
    assert after.build_rate_deg_per_30m != before.build_rate_deg_per_30m
    bad = node.set_parameters([Parameter("assembly.lambda3_m", value=2.0)])[0]
    assert not bad.successful and "k1+k2+k3+k4" in bad.reason
    assert node.get_parameter("assembly.lambda3_m").value == pytest.approx(4.191)
    out_of_range = node.set_parameters([Parameter("bit.xi", value=-5.0)])[0]
    assert not out_of_range.successful
    choice = node.set_parameters([Parameter("model.upper", value="hinged")])[0]
    assert not choice.successful and "model.upper" in choice.reason
    read_only = node.set_parameters([Parameter("topics.wob", value="other")])[0]
    assert not read_only.successful
    assert node.advisor.model.formulation == "thesis"  # the accepted change is kept


# -- what the node is given is what it declares (no rclpy private state is read) ---------------

def _params_file(tmp_path: Path, text: str) -> str:
    p = tmp_path / "p.yaml"
    p.write_text(text, encoding="utf-8")
    return str(p)


@pytest.mark.parametrize("section", ["/**", "/bha_advisor", "bha_advisor"])
def test_params_file_sections_the_node_reads(section: str, tmp_path: Path) -> None:
    """A second file gives one value over the shipped one: together they hold the assembly."""
    path = _params_file(tmp_path, f"{section}:\n  ros__parameters:\n    bit:\n      xi: 12.0\n")
    h = Harness()
    try:
        node = AdvisorNode(context=h.context, argv=[],
                           cli_args=["--ros-args", "--params-file", str(PARAMS_FILE), "--params-file", path])
        assert node.get_parameter("bit.xi").value == 12.0 and node.advisor.model.eta == pytest.approx(12.0)
        assert node.params_warnings == []
        node.destroy_node()
    finally:
        h.close()


def _shipped_without(key: str) -> str:
    """The shipped params file with the line of one parameter (``section.name``) left out."""
    section, name = key.split(".")
    lines = PARAMS_FILE.read_text(encoding="utf-8").splitlines(keepends=True)
    start = lines.index(f"    {section}:\n")
    drop = next(i for i in range(start + 1, len(lines)) if lines[i].startswith(f"      {name}:"))
    return "".join(lines[:drop] + lines[drop + 1:])


@pytest.mark.parametrize("key", ASSEMBLY_REQUIRED)
def test_params_file_missing_a_parameter_of_the_assembly_is_refused_by_name(key: str, tmp_path: Path) -> None:
    path = _params_file(tmp_path, _shipped_without(key))
    h = Harness()
    try:
        with pytest.raises(ConfigError) as err:
            AdvisorNode(context=h.context, cli_args=["--ros-args", "--params-file", path], argv=[])
        assert err.value.key == key and path in str(err.value) and "given in full" in str(err.value)
        # the CLI's reader refuses it with the same words
        with pytest.raises(ConfigError) as cli:
            read_params_file(path)
        assert str(cli.value) == str(err.value)
        # the parameter given with -p (a number) or as an override completes it
        value = read_params_file(PARAMS_FILE)[key]
        given = ({"parameter_overrides": [Parameter(key, value=value)]} if isinstance(value, bool)
                 else {"cli_args": ["--ros-args", "--params-file", path, "-p", f"{key}:={value!r}"]})
        node = AdvisorNode(context=h.context, argv=["--ros-args", "--params-file", path], **given)
        node_value = node.get_parameter(key).value
        node.destroy_node()
        assert node_value == value
    finally:
        h.close()


def test_params_file_leaving_out_an_intended_default_is_named_in_a_warning(tmp_path: Path) -> None:
    """The default is used, and the warning names the file, the parameter and the value; it goes
    to the node's log (read back from /rosout)."""
    path = _params_file(tmp_path, _shipped_without("assembly.youngs_modulus_pa"))
    h = Harness()
    logged: list[Log] = []
    h.node.create_subscription(Log, "/rosout", logged.append, ROSOUT_QOS)
    try:
        node = AdvisorNode(context=h.context, cli_args=["--ros-args", "--params-file", path], argv=[])
        expected = f"{path}: 'assembly.youngs_modulus_pa' not given: using 210000000000.0 Pa"
        assert node.params_warnings == [expected]
        assert node.advisor.model.assembly.youngs_modulus_pa == 210e9
        assert h.wait_for(lambda: any(m.msg == expected and m.name == "bha_advisor" for m in logged), 30.0)
        node.destroy_node()
    finally:
        h.close()


def test_node_without_a_params_file_says_whose_assembly_it_runs() -> None:
    h = Harness()
    try:
        node = AdvisorNode(context=h.context, argv=[])
        assert len(node.params_warnings) == 1
        assert "no params file" in node.params_warnings[0] and "case study" in node.params_warnings[0]
        node.destroy_node()
    finally:
        h.close()


@pytest.mark.parametrize(("text", "key"), [
    ("bha_advisor:\n  ros__parameters:\n    bit:\n", "bit"),
    ("bha_advisor:\n  ros__parameters:\n    assembly: {}\n", "assembly"),
    ("bha_advisor:\n  ros__parameters: {}\n", "bha_advisor.ros__parameters"),
])
def test_params_file_with_an_empty_section_is_refused_with_the_file_name(text: str, key: str,
                                                                          tmp_path: Path) -> None:
    path = _params_file(tmp_path, text)
    h = Harness()
    try:
        with pytest.raises(ConfigError) as err:
            AdvisorNode(context=h.context, cli_args=["--ros-args", "--params-file", path], argv=[])
        assert err.value.key == key and str(err.value).startswith(path) and "empty section" in str(err.value)
    finally:
        h.close()


@pytest.mark.parametrize(("text", "error", "needle"), [
    ("other_node:\n  ros__parameters:\n    bit:\n      xi: 12.0\n", ConfigError,
     "no section applies to node /bha_advisor"),
    ("bha_advisor:\n  ros__parameters:\n    bit:\n      xii: 12.0\n", ParameterError, "'bit.xii'"),
    ("bha_advisor:\n  ros__parameters:\n    bit:\n      xi: 12.0\n      xi: 13.0\n", ConfigError,
     "duplicate key"),
])
def test_params_file_refused_by_the_node(text: str, error: type[Exception], needle: str,
                                         tmp_path: Path) -> None:
    path = _params_file(tmp_path, text)
    h = Harness()
    try:
        with pytest.raises(error, match=needle):
            AdvisorNode(context=h.context, cli_args=["--ros-args", "--params-file", path], argv=[])
    finally:
        h.close()


def test_unknown_override_and_p_argument_are_refused() -> None:
    h = Harness()
    try:
        with pytest.raises(ParameterError, match=r"'advisor\.target_build_rate'"):
            AdvisorNode(context=h.context, argv=[],
                        parameter_overrides=[Parameter("advisor.target_build_rate", value=0.1)])
        with pytest.raises(ParameterError, match=r"'bit\.xii'"):
            AdvisorNode(context=h.context, argv=[], cli_args=["--ros-args", "-p", "bit.xii:=3.0"])
        node = AdvisorNode(context=h.context, argv=[], cli_args=["--ros-args", "-p", "other_node:speed:=3.0",
                                                                 "-p", "bha_advisor:bit.xi:=3.0"])
        assert node.get_parameter("bit.xi").value == 3.0  # a -p for another node is not ours to check
        node.destroy_node()
    finally:
        h.close()


def test_ros_parameter_arguments() -> None:
    files, names = ros_parameter_arguments(
        ["prog", "--params-file", "not_ros.yaml", "--ros-args", "--params-file", "a.yaml", "-p", "x.y:=1",
         "--param", "n:z:=2", "-r", "a:=b", "--", "--params-file", "after.yaml"])
    assert files == ["a.yaml"] and names == ["x.y", "n:z"]


def test_a_change_another_callback_rejects_changes_nothing(rig: tuple[Harness, AdvisorNode]) -> None:
    """The on-set callback only validates: when a later validator rejects the set, the node has
    not reconfigured and not published (the reconfiguration runs only after the values are set)."""
    from rcl_interfaces.msg import SetParametersResult

    h, node = rig
    h.wait_subscribers()
    h.send_wob(1.0, 150e3)
    h.send_survey(1.2, 1500.0, INC)
    h.wait_advisory(lambda a: a.survey_md_m == 1500.0)
    # rclpy runs the most recently added validator first: put the veto after the node's own
    node.remove_on_set_parameters_callback(node._validate_parameters)
    node.add_on_set_parameters_callback(lambda ps: SetParametersResult(successful=False, reason="veto"))
    node.add_on_set_parameters_callback(node._validate_parameters)
    res = node.set_parameters([Parameter("model.formulation", value="thesis")])[0]
    assert not res.successful and res.reason == "veto"
    h.spin_for(0.5)
    assert node.advisor.model.formulation == "consistent"
    assert node.get_parameter("model.formulation").value == "consistent"
    assert not any(a.formulation == "thesis" for a in h.advisories)


def test_node_advisory_names_its_tvd_datum() -> None:
    """The node's advisory carries projection.tvd_datum in words, the TVDs below it."""
    h = Harness()
    node = AdvisorNode(context=h.context, argv=[], parameter_overrides=[
        Parameter("calibration.mode", value="online"), Parameter("projection.tvd_datum", value="RKB"),
        Parameter("projection.tie_in_tvd_m", value=500.0)])
    h.add(node)
    try:
        h.wait_subscribers()
        h.send_wob(1.0, 150e3)
        h.send_survey(1.2, 1500.0, INC)
        adv = h.wait_advisory(lambda a: a.survey_md_m == 1500.0 and math.isfinite(a.projected_tvd_at_bit_m))
        assert adv.tvd_datum == "TVD below RKB (first station at 500.00 m)"
        assert adv.projected_tvd_at_bit_m > 500.0
    finally:
        node.destroy_node()
        h.close()
