# OPC UA mapping of bha_advisor_opcua_bridge and `bha-advisor opcua-serve`:
# field -> node id, unit (by name; others are refused) and an optional scale
# (SI value = raw * scale * unit factor). Node ids in OPC UA text form:
# ns=<index>; or nsu=<namespace URI>; then i=<number>, s=<string>, g=<GUID> or b=<base64>.
#
# Fields and their units:
#   wob, steering_force: N, KN, KDN (10 kN), KLB (1000 lbf)
#   bit_depth, survey_md: M, F
#   inclination, azimuth, toolface: DEG, RAD
#   steering_ratio: PCT, FRACTION (of actuator.force_max_n; signed, > 0 builds)
# Map steering_force or steering_ratio, not both. A sample is the main variable (wob,
# steering_*, survey_md) with its companions (bit_depth; toolface; inclination and azimuth)
# at the same source timestamp.
#
# EXAMPLE node ids: CHANGE THEM to your rig's (browse its server, or ask the rig contractor).
nodes:
  wob: {node: "ns=2;s=Rig.SurfaceWOB", unit: KN}
  bit_depth: {node: "ns=2;s=Rig.BitDepth", unit: M}
  steering_ratio: {node: "ns=2;s=Rig.RSS.SteeringRatio", unit: PCT}
  toolface: {node: "ns=2;s=Rig.RSS.Toolface", unit: DEG}
  survey_md: {node: "ns=2;s=Rig.Survey.MeasuredDepth", unit: M}
  inclination: {node: "ns=2;s=Rig.Survey.Inclination", unit: DEG}
  azimuth: {node: "ns=2;s=Rig.Survey.Azimuth", unit: DEG}
