# Thesis case study (Part IV): Gyrodata Well-Guide 7-100 Series in an 8 1/2 in hole.
# Reading of Table 7 per ../shared/MODEL.md §7. Units are in the key names; lengths may be
# given in m (key suffix _m), ft (_ft) or in (_in), forces in N (_n) or kN (_kn).
assembly:
  # "The length of the RSS is about 25 feet": ell, bit -> upper (second) stabilizer.
  length_ft: 25.0
  # lambda1 = lambda2 = lambda4 = 3.75 ft, so k1 = k2 = k4 = 0.15 and k3 = 0.55 (MODEL.md §7).
  lambda1_ft: 3.75    # bit -> first stabilizer
  lambda2_ft: 3.75    # first stabilizer -> lower housing bearing
  lambda3_ft: 13.75   # between the housing bearings (25 - 3 * 3.75)
  lambda4_ft: 3.75    # upper housing bearing -> upper stabilizer
  # Actuator at the middle of lambda3 (thesis eq 74): Lambda = k2 + k3/2 = 0.425.
  actuator_from_upper_stabilizer_ft: 10.625
  # Stiffness as an equivalent drill collar (Table 7): OD 7 1/4 in, ID 2 1/4 in, steel,
  # E = 210 GPa, rho = 8000 kg/m^3, no buoyancy (reproduces Tables 3-5):
  # w = 1888.9 N/m, EI = 1.1744e7 N m^2, Upsilon = 14.05.
  od_in: 7.25
  id_in: 2.25
  first_stabilizer: true
  # Table 7: "Max. RSS force 7.5 kN".
  actuator_force_max_kn: 7.5
bit:
  # 8 1/2 in PDC bit: a = 4.25 in. Table 7 prints "2b = 9 1/2", which conflicts with Fig. 33
  # (4.25 in called half, 17 in double); MODEL.md §7 takes b = 8.5 in, so nu = b/a = 2.
  radius_in: 4.25
  gauge_height_in: 8.5
  # "the number xi characterizing the interactions ... is chosen equal to 75": eta = 75.
  xi: 75.0
  # Frictional threshold G1 = 10 kN (MODEL.md §1), Gamma1 = 0.695.
  g1_kn: 10.0
model:
  formulation: consistent   # or thesis (reproduces the printed closed forms)
  upper: blocked            # upper stabilizer rotation: blocked or free
